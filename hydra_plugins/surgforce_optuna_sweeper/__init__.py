"""surgforce's Optuna sweeper for Hydra (``hydra/sweeper=optuna``, conf/hydra/sweeper/optuna.yaml).

A distinct module name: the installed hydra-optuna-mlflow-sweeper owns ``hydra_plugins.hydra_optuna_sweeper``.
``hydra_plugins`` is a namespace package (no ``__init__.py`` beside this folder), so Hydra finds this plugin
when the repository root is on ``sys.path`` (``python train.py`` from the root, or ``PYTHONPATH``).
"""
