"""surgforce models: networks and estimators; nothing about files or folds."""
