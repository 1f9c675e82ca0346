# Unseen camera views (the generic protocol group_sets): train on the listed view angles, test on the
# listed ones (null: every other view); validation is carved from the training views only, never from a test view:
# val_groups null -> val_fraction of the training views' sequences (whole sequences), a list -> those training views.
# The default is the paper's: train 75 / 60 / 45 deg, test the 10 others.
name: group_sets
group_col: view_deg
train_groups: [75, 60, 45]
test_groups: null
val_groups: null
val_fraction: 0.2
val_group_col: sequence
link_col: sequence          # one pull filmed by several cameras: its training-view recordings leave training when another view of it is tested
