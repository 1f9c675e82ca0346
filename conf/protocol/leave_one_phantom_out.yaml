# Leave one phantom out: fold out_<k> tests instance k of every phantom kind (the medical model and the designed
# models, with and without plaque), none of whose demonstrations is in training or validation; validation
# recordings are carved from the training phantoms' demonstrations, stratified on whether a demonstration holds
# abnormal force (a third of them do at the default size; a random draw of 3 often held none, so the force-mode
# network could neither be selected nor have its cut tuned on validation).
name: leave_one_group_out
group_col: phantom_index
val_fraction: 0.15
val_stratify_col: abnormal_fraction
