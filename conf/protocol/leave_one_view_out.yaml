# One fold per camera view: all its recordings are tested, validation is carved from the other views.
name: leave_one_group_out
group_col: view_deg
val_fraction: 0.2
