# The perforation paper's 4-fold cross-validation over demonstrations.
name: group_kfold
group_col: recording_id
n_splits: 4
stratify_col: null
val_fraction: 0.0        # the SVM has no model selection; the neural experiment sets a validation share
val_group_col: recording_id
