# Group k-fold over demonstrations (recording_id), 4 folds: each demonstration tested once, stratified on
# perforated (event-free demonstrations spread over the folds). Validation is carved from the training
# demonstrations at random (pipelines/protocols.py): at the default size every fold keeps 6-8 perforating ones there.
name: group_kfold
group_col: recording_id
n_splits: 4
stratify_col: perforated   # every fold tests 10 perforating + 2 event-free demonstrations (default size); a class with fewer groups than folds falls back to unstratified
val_fraction: 0.2        # 7 of 36 training demonstrations per fold (default size): early stopping, the SVM grid, val/ metrics
val_group_col: recording_id
