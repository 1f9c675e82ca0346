# Unseen camera views: train on the listed view angles, test on every other view; validation is
# carved from the training views by whole sequences (never from a test view).
name: holdout
group_col: view_deg
train_groups: [75, 60, 45]
val_fraction: 0.2
val_group_col: sequence
