# Local SQLite store in the repository root; `mlflow ui --backend-store-uri sqlite:///mlflow.db`.
uri: sqlite:///mlflow.db
experiment: surgforce-${dataset.name}
artifact_location: ${paths.root}/mlartifacts
