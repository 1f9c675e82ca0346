# Leave-users-out k-fold: whole users are tested.
name: group_kfold
group_col: user
n_splits: 3
stratify_col: null
val_fraction: 0.2
val_group_col: recording_id
