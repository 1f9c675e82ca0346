# One fold per camera view: all its recordings are tested, validation is carved from the other views
# by whole sequences; a pull filmed by several cameras (one `sequence`) never sits on both sides.
name: leave_one_group_out
group_col: view_deg
val_fraction: 0.2
val_group_col: sequence
link_col: sequence
