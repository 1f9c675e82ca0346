# Group k-fold over demonstrations (recording_id), 4 folds: each demonstration tested once.
name: group_kfold
group_col: recording_id
n_splits: 4
stratify_col: null
val_fraction: 0.2        # 2 of 9 training demonstrations per fold (default size): early stopping, the SVM grid when set, val/ metrics
val_group_col: recording_id
