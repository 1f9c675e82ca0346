"""Operations tools beside the pipeline (they run no experiment): the team's mlflow tracking server on
PostgreSQL (``tracking_server``, ``make server``)."""
