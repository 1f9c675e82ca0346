# Unseen tissue: one fold per tissue; all its recordings are tested, none is trained on.
name: leave_one_group_out
group_col: tissue
val_fraction: 0.1
