# @package _global_
# evaluate.py settings of the endovascular family:
#   mode=navigation  the closed-loop navigation study (Table 1, case III, recoveries, Fig. 8 / 9 / 10 style plots)
#   mode=dagger      DAgger rounds from the behaviour-cloned networks (pipelines/families/endovascular/dagger.py): the
#                    BC + DAgger action network the navigation study's cnn_multi_dagger condition runs, the curve per round
#   mode=tables      the offline accuracy table from mlflow and the study tables again from the study's episodes
navigation:
  experiment: endovascular_table1                       # the training experiment whose checkpoints drive the CNN conditions
  checkpoint_root: ${paths.root}/checkpoints/${dataset.family}/${navigation.experiment}
  report_dir: ${tables.runs_dir}/${navigation.experiment}   # its folds.json: the held-out check
  dagger_checkpoint: ${dagger.checkpoint_root}/${dagger.training_data}/action/best.ckpt   # cnn_multi_dagger's action network (mode=dagger)
  test_index: 0                                         # the phantom instance (of every kind) the folds below hold out: the test phantoms
  training_data:                                        # <variant>/<fold> of the training experiment's checkpoints (all hold out instance 0)
    case: {I: case_I/holdout, II: case_II/holdout}      # "case data": the tested case group's own demonstrations (none for III: not run)
    multi: multi/holdout                                # "multi-data" (the fold holding out instance 0: endovascular_table1)
  # cnn_multi: eye-hand servoing on the multi-data networks (behaviour cloning); cnn_multi_dagger: the multi-data action network
  # after DAgger (mode=dagger) with the same force CNN; push_servo: always push + the force CNN's avoiding (the trivial baseline
  # of the action CNN); yang_<case>: Yang's fixed sequence from <case>'s start; random; expert: the demonstrator in the loop
  # (upper bound). Two more, run by the case-data study (studies/dvc.yaml, experiment=endovascular_case_data): cnn_case, the
  # servoing on each case group's own networks (training_data.case), and cnn_multi_threshold, the force threshold in place of
  # the force CNN
  conditions: [cnn_multi, cnn_multi_dagger, push_servo, "yang_I(a)", "yang_I(b)", "yang_II(a)", "yang_II(b)", random, expert]
  cases: ["I(a)", "I(b)", "II(a)", "II(b)", "II(c)", "III(a)", "III(b)"]
  episodes_per_case: 4                                  # per case and condition (the paper: 50; 200 for case III); see by_size
  time_limit_s: 100.0                                   # success: the target reached within 100 s of robot time (the paper)
  max_actions: 700                                      # decisions per episode at most (a cap on computation; 100 s is ~430 actions)
  seed: 300                                             # the study's own random stream (start perturbations, noise)
  # the servoing's rotation cap (not in the paper; null = the paper's argmax controller): after this many rotate decisions in
  # a row the next takes the most probable other action (30 x 6 deg = a half turn: the J tip has swept every in-plane side);
  # without it the memoryless network spins the J tip on the spot until the time limit in most failed episodes
  max_rotations: 30
  avoid: {pull_back_mm: 2.4, rotate_deg: 150.0}         # the servoing's avoiding actions (the paper gives no values: the demonstrators' median)
  expert_style: ${navigation.yang.style}                # the upper bound: the expert planner of this operator style in the loop
  yang:
    style: null                                         # operator style generating Yang's fixed sequences (null: the planner's first)
    seed: 17                                            # the reference start of each source case
  episodes_of: {}                                       # condition -> fewer episodes per case than episodes_per_case (the rest: end "not_run")
  only_cases:                                           # conditions run on some cases only (the others: not applicable, no episode)
    cnn_multi_threshold: ["III(a)", "III(b)"]           # the force-mode baseline matters where the force matters: obstacle passing
  plots: {case: "III(b)", condition: cnn_multi}         # Fig. 9 / 10: this case, this condition beside the expert
  by_size:                                              # settings of a size on top of the above
    # smoke: the smoke store's cases, short limits (seconds)
    smoke: {episodes_per_case: 1, cases: ["I(a)", "II(a)", "III(b)"], time_limit_s: 20.0, max_actions: 60,
            conditions: [cnn_multi, cnn_multi_dagger, push_servo, "yang_I(a)", random, expert]}
    # default: 10 episodes per case for every CNN condition, always-push and the expert (the verdict needs intervals that can
    # separate: 3 per case could not), the test phantoms in turn (case II's 3 designed kinds); Yang's sequences (replayed, an
    # oracle generated on the test phantom) twice per case, the random policy, which reaches no target, once on one case per
    # group. An episode costs about 5 ms of physics per action at the coarse resolution (+ 1.5 ms rendering and ~1 ms for the
    # two networks); a failed one runs 430-640 actions (100 s of robot time), a success 80-200
    default:
      episodes_per_case: 10
      episodes_of: {"yang_I(a)": 2, "yang_I(b)": 2, "yang_II(a)": 2, "yang_II(b)": 2, random: 1}
      only_cases: {cnn_multi_threshold: ["III(a)", "III(b)"], random: ["I(b)", "II(b)", "III(b)"]}
    # paper: the paper's 50 tests per case (200 for case III: run with navigation.episodes_per_case=200 navigation.cases=[...])
    paper: {episodes_per_case: 50}
dagger:
  experiment: ${navigation.experiment}                  # the training experiment whose behaviour-cloned networks DAgger starts from
  training_data: ${navigation.training_data.multi}      # their <variant>/<fold>: rollouts on its training phantoms, success on its validation ones
  bc_checkpoint_root: ${navigation.checkpoint_root}
  bc_report_dir: ${navigation.report_dir}               # its folds.json: the fold's train / val / test recordings
  checkpoint_root: ${paths.root}/checkpoints/endovascular_dagger   # <training_data>/action/best.ckpt: the selected round; rounds/: the work folder
  # DAgger rounds after behaviour cloning (round 0). 1 at the default size (make repro's budget): the 2026-12-23 evening run
  # with 2 rounds (twice, the same numbers) selected round 1 (validation success 4, 7 and 6 of 21 episodes in rounds 0-2), so
  # round 2 cost 70 s and was not kept; an afternoon run, before the holdout networks, had peaked at round 2 (15 of 21; round
  # 3: 13 of 21). More rounds extend a finished run (dagger.rounds=3 resumes the rounds already done)
  rounds: 1
  beta: {start: 0.5, decay: 0.5}                        # the expert's action executed with probability start * decay^(i-1) in round i
  episodes_per_case: 2                                  # mixture rollouts per case and round on the training phantoms
  val_episodes_per_case: 2                              # closed-loop episodes per case on the validation phantoms (the curve, the selection)
  cases: ${navigation.cases}
  expert_style: steady                                  # the memoryless labeller's operator style (its slips are off)
  init: warm                                            # warm: each round fine-tunes the previous round's network; scratch: afresh
  train_overrides: []                                   # overrides of the training experiment's config for the rounds' fits (e.g. "dagger.train_overrides=['trainer.max_epochs=60']")
  seed: 500
  by_size:
    smoke: {rounds: 1, episodes_per_case: 1, val_episodes_per_case: 1, cases: ["I(a)", "II(a)", "III(b)"]}
tables:
  navigation_episodes: ${paths.root}/reports/endovascular_navigation/episodes.csv
