# Group k-fold over demonstrations (recording_id), 4 folds: each demonstration tested once.
name: group_kfold
group_col: recording_id
n_splits: 4
stratify_col: null
val_fraction: 0.0        # the SVM has no model selection; the neural experiment sets a validation share
val_group_col: recording_id
