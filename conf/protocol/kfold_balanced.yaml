# Five folds of equal size balanced over task, tissue and operator.
name: balanced_kfold
balance_cols: [task, tissue, operator]
n_splits: 5
val_fraction: 0.1
