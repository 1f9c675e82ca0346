# @package _global_
# evaluate.py settings of the perforation family: the simulated haptic exploration study (Table II).
exploration:
  checkpoint: ${paths.root}/checkpoints/perforation_online/fold0/best.joblib   # trained by experiment perforation_online
  subjects: [S1, S2, S3, S4, S5]
  presses: 16        # presses per subject at most (alternating films A and B)
  image_delay_ms: 200
  latch_withdraw_mm: 1.0   # level 2 stops the advance until the operator withdraws this far; null: no latch
  seed: 200
