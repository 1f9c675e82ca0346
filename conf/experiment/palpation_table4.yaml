# @package _global_
# Table IV: Fz on unseen tissue (leave one tissue out) and three-axis forces (5-fold), against the
# Fz baseline (5-fold, all inputs) of the same model.
defaults:
  - base/palpation
  - override /protocol: variants

name: palpation_table4
protocol:
  variants:
    fz_baseline: {overrides: []}
    fz_unseen_tissue:
      overrides: []
      protocol: {name: leave_one_group_out, group_col: tissue, val_fraction: 0.1}
    combined: {overrides: ["model.outputs=[fx,fy,fz]"]}
