# @package _global_
# evaluate.py settings of the perforation family: the simulated haptic exploration study (Table II).
exploration:
  checkpoint: ${paths.root}/checkpoints/perforation/perforation_online/fold0/best.skops   # trained by experiment perforation_online
  # the trivial baseline in the loop: the force-ratio rule of the same fold (experiment perforation_force_ratio)
  # driving the same safety controller; null leaves the baseline row out of Table II
  baseline_checkpoint: ${paths.root}/checkpoints/perforation/perforation_force_ratio/fold0/best.json
  subjects: [S1, S2, S3, S4, S5]   # names only: each subject is drawn from subject_population with its own seed
  presses: 16        # presses per subject at most (alternating films A and B)
  image_delay_ms: 200
  latch_withdraw_mm: 1.0   # level 2 stops the advance until the operator withdraws this far; null: no latch
  seed: 200          # the study's own seed stream: its films are never a demonstration's film (held-out draws)
  # Films of the study's batch: dataset.simulate.film with these keys on top (datasets/perforation/physics.py
  # FilmPopulation). Empty: the same population as the demonstrations, new films; e.g.
  # {stiffness_log_mean: 0.1} models a batch 10 % stiffer on average than the training films.
  film_batch: {}
  # Subjects (datasets/perforation/simulator.py SubjectPopulation, rationale there): the intended-force
  # ceiling is log-normal, median 1.5 N (0.25-0.8 of the median film's f_p of 3.4 N), so with the
  # reaction-time overshoot about two thirds of subjects perforate with conventional feedback, not all;
  # the wanted visual deformation straddles the median tear deflection (6 mm).
  subject_population:
    speed_mm_s: [5.0, 9.0]
    reaction_s: [0.20, 0.28]
    first_press_N: [0.8, 1.5]
    escalation: [0.06, 0.15]
    max_press_median_N: 1.5
    max_press_log_sd: 0.35
    visual_depth_mm: [3.5, 7.0]
