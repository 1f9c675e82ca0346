# Data-scaling study of suture Table 2 (pipelines/data_scaling.py): the proposed network and the strongest
# trivial baseline (ridge on the tool position), trained on 25 / 50 / 100 % of the training sequences of the
# training views; one fold (the unseen-view holdout), so the spread is over the 10 test views.
experiment: suture_table1
fractions: [0.25, 0.5, 1.0]
overrides:
  - "model.stages=[encoder,proposed,ridge_position]"
metric: {name: "RMSE [N] on unseen views", higher_is_better: false}
rows:
  Proposed network: {column: rmse_proposed, keys: "rmse_proposed.v*.mean"}
  Ridge on tool position (baseline): {column: rmse_ridge_position, keys: "rmse_ridge_position.v*.mean"}
