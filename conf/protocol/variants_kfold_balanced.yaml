# Variants over balanced k-fold (the same folds for every variant): an architecture table, an ablation without its own variants.
# The base protocol once per variant given by the experiment (protocol.variants: name -> overrides
# and optionally its own protocol); one nested mlflow run per variant and fold.
name: variants
base: {name: balanced_kfold, balance_cols: [task, tissue, operator], n_splits: 5, val_fraction: 0.1}
variants: {}
