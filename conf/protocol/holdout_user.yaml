# The paper's protocol: train on one user's trials, test on the other users.
name: holdout
group_col: user
train_groups: [U0]
val_fraction: 0.2          # share of the training trials held out for model selection
val_group_col: recording_id
