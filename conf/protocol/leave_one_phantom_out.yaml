# Leave one phantom out: fold out_<k> tests instance k of every phantom kind (the medical model and the designed
# models, with and without plaque), none of whose demonstrations is in training or validation; validation
# recordings are carved from the training phantoms' demonstrations.
name: leave_one_group_out
group_col: phantom_index
val_fraction: 0.15
