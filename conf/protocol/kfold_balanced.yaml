# Five folds balanced over task, tissue and operator (the palpation paper: 5 x 46 recordings).
name: balanced_kfold
balance_cols: [task, tissue, operator]
n_splits: 5
val_fraction: 0.1
