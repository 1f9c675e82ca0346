# Group k-fold over trials (each recording is tested exactly once), stratified by user.
name: group_kfold
group_col: recording_id
n_splits: 5
stratify_col: user
val_fraction: 0.15
val_group_col: recording_id
