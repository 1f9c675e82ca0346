# Ablation: the base protocol once per input variant (the model is built without the removed input);
# one nested mlflow run per variant and fold.
name: variants
base: {name: balanced_kfold, balance_cols: [task, tissue, operator], n_splits: 5, val_fraction: 0.1}
variants:
  all: {overrides: []}
  no_modulus: {overrides: [model.inputs.modulus=false]}
  no_imu: {overrides: [model.inputs.imu=false]}
  no_video: {overrides: [model.inputs.video=false]}
