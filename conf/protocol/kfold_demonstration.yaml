# Group k-fold over demonstrations (recording_id), 4 folds: each demonstration tested once, stratified on
# perforated (event-free demonstrations spread over the folds). Validation is carved from the training
# demonstrations at random (pipelines/protocols.py): at the default size every fold keeps 1-2 perforating ones there.
name: group_kfold
group_col: recording_id
n_splits: 4
stratify_col: perforated   # every fold tests 3 perforating + 1 event-free demonstration (default size); a class with fewer groups than folds falls back to unstratified
val_fraction: 0.2        # 2 of 12 training demonstrations per fold (default size; 1-2 perforating): early stopping, the SVM grid, val/ metrics
val_group_col: recording_id
