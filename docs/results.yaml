# The results pages of the documentation site (docs/results/*.md, docs/results/img/*.png), written by
# `python -m pipelines.docs_pages` from the report files listed here: the dvc stage docs_results, run by
# `dvc repro` after the tables. Every number on those pages comes from the files below; the text here
# says what the tables mean and holds no figure of a table. A figure or table added here: add the file
# (its page, or docs/results/img/<name>.png) to the outs of docs_results in dvc.yaml, and the report
# folder it comes from to its deps (tests/repo/test_docs_site.py checks both).
out_dir: docs/results

index:
  title: Results
  intro: |
    The results of `make repro` (`dvc repro`) at the default size, on simulated data, one page per
    family, each made of the family's main tables and figures as the pipeline wrote them under
    `reports/`. Every table carries its family's strongest trivial baseline, run by the same fold loop
    and metric code, with each model's margin over it; anything tuned (thresholds, noise levels, ridge
    penalties, the matched alarm level, the cut for a common false-alarm rate) is tuned on the
    validation recordings carved from the training groups. Every learned model is trained under the
    recipe of [Running things](../running.md) (standardised targets, early stopping within step /
    epoch budgets, decision cuts tuned on validation like the baselines'); each main table ends with
    the count of folds that ended at their budget while still improving.

    The runs behind each table (experiment, mlflow run id, size, git commit, config hash, folds) are
    listed in `reports/provenance/<folder>.md`; the studies pipeline (`dvc repro studies/dvc.yaml`,
    outside `make repro`) writes its tables to `studies/reports/<stage>/`, which these pages do not
    show. To rebuild these pages from the reports: `python -m pipelines.docs_pages` (or
    `dvc repro -s docs_results`); `python -m pipelines.docs_pages --check` says whether the committed
    pages are the reports'.

pages:
  - name: scleral
    title: Scleral results
    summary: early warning of unsafe scleral force (model comparison, common false-alarm rate, closed-loop replay)
    intro: |
      Default size: trained on U0, tested on U1-U5 (simulator behaviour `paper`). See
      [the scleral family](../families/scleral.md) for the simulator, the labels and the choices.

      beta: events warned strictly before the onset within one common 500 ms look-back (every
      predictor alike); beta_react: warned at lead >= 250 ms (the reaction time); warning time: median
      lead; false alarms per minute of test time; F1 per window at each predictor's own cut (the
      networks' tuned on validation by the same F1 search as the baselines' levels). Margins are
      paired over the test users; the oracle's "headroom" is its margin over the strongest baseline,
      and it is never the best row. The oracle (`scleral_oracle_h500`, "oracle (not deployable)") is
      the same LSTM also given the simulator's hidden lapse state: a learned ceiling, limited by its
      training data as any model is.

      The validation split is stratified on whether a trial's peak force crosses the unsafe level
      (`protocol.val_stratify_col`), so every size's split holds a dangerous window to select on; the
      margin of a network moves with the few trials it is selected on. The instantaneous threshold at
      160 mN warns at the onset, so under the strict definition it predicts nothing (beta 0); a
      threshold a little lower (tuned on validation) warns early: the simulated force ramps smoothly
      into every event. At a common false-alarm rate (`matched_false_alarm_rate.md`) the cut is chosen
      per fold on validation and test figures are reported, so the test rates differ;
      `equal_test_false_alarm_rate.md` compares every predictor at one common test rate, interpolated
      on its test curve, with Wilson intervals over the test events. The 5-fold cross-validation over
      trials is in the studies pipeline (`dvc repro studies/dvc.yaml:scleral_kfold`).

      The closed-loop replay (`reports/scleral_replay/`) runs users x repetitions x conditions
      (`replay_users`, `replay_reps` in `params.yaml`) on common trial seeds; the streaming predictors
      warn at their tuned cut. C0 no warning, C1 the instantaneous alarm at the unsafe threshold, C1m
      the instantaneous alarm at the level whose open-loop alarm rate on the LSTM's validation trials
      matches the LSTM's, C2 / C3 the LSTM 250 / 500 ms ahead.
    reports:
      - file: reports/scleral_tables/model_comparison.md
        title: Model comparison
      - file: reports/scleral_tables/operating_curves.png
        title: Operating curves
        note: beta, beta at the reaction time, and lead against false alarms per minute, per predictor (`python evaluate.py mode=tables`).
      - file: reports/scleral_tables/matched_false_alarm_rate.md
        title: At a common false-alarm rate, cut chosen on validation
      - file: reports/scleral_tables/equal_test_false_alarm_rate.md
        title: At one common test false-alarm rate
      - file: reports/scleral_replay/table1_alpha.md
        title: "Replay: Table I (alpha per user and condition)"
      - file: reports/scleral_replay/table2_beta.md
        title: "Replay: Table II (beta)"
      - file: reports/scleral_replay/table3_warning_time.md
        title: "Replay: Table III (early warning time)"
      - file: reports/scleral_replay/alarm_costs.md
        title: "Replay: alarms, false alarms and compliance"
      - file: reports/scleral_replay/operating_time.md
        title: "Replay: operating time"
      - file: reports/scleral_replay/alpha_by_condition.png
        title: "Replay: alpha by condition"
      - file: reports/scleral_replay/replay_U1_C3.png
        title: "Replay: a trial of U1 under C3 (Fig. 7 style)"
      - file: reports/scleral_replay/fbg_calibration.png
        title: FBG calibration (Fig. 6 style)

  - name: perforation
    title: Perforation results
    summary: perforation-risk classifiers against the force-ratio rule (Table I, model comparison) and the exploration study (Table II)
    intro: |
      Default size: 40 perforating + 8 event-free simulated demonstrations, 4 stratified folds. See
      [the perforation family](../families/perforation.md) for the simulator, the front end and the
      choices.

      Films vary in stiffness, thickness and tear deflection, so f_p varies between films; exploratory
      pushes stop on a felt-force or seen-depth target drawn independently of the film. Each fold
      tests 10 perforating + 2 event-free demonstrations; 7 of its 36 training demonstrations are
      carved off for validation. Rows name the features they use (the paper's six unless a config
      names others). Margins are against the force-ratio rule (f_p from the training demonstrations,
      the strongest baseline), paired over folds; the oracle rows (the rule knowing each test film's
      true stiffness, or its true f_p: the labels are that rule) are not deployable and never the best
      row. Event-free films have no f_p and so no risk level: they measure false alarms (level 2
      raised on a trace that never perforates). The 'online' columns run a model trained on smoothed
      features on the online detector's forward-filter features; a model trained on filter features
      (`perforation_online`) is its own online evaluation and is the online detector. The GRU and the
      force-only SVM are in the studies pipeline (`dvc repro studies/dvc.yaml:perforation_models`,
      `studies/reports/perforation_models/`), on the same folds.

      Exploration study (Table II): simulated subjects drawn from a documented population, films from
      a stream the detector never trained on, conventional feedback against the detector and the
      force-ratio rule in the same safety controller.
    reports:
      - file: reports/perforation_tables/model_comparison.md
        title: Model comparison
      - file: reports/perforation_tables/perforation_table1/table1_cross_validation.md
        title: Table I, the paper's SVM on its six features
      - file: reports/perforation_tables/perforation_svm_contact_depth/table1_cross_validation.md
        title: Table I, the SVM with the contact depth x_c
      - file: reports/perforation_tables/perforation_svm_contact_depth/confusion_all_folds.png
        title: Confusion over all folds, the SVM with the contact depth x_c
      - file: reports/perforation_exploration/table2_user_experiment.md
        title: Table II, the exploration study

  - name: palpation
    title: Palpation results
    summary: palpation force from video, IMUs and the modulus against ridge baselines (Table II)
    intro: |
      Default size: 96 simulated recordings of 12 s, 32 x 32 frames, 5 balanced folds. See
      [the palpation family](../families/palpation.md) for the simulator, the backbones, the network
      and the statistics.

      The default model reads frozen EfficientNet-Lite0 ImageNet features (offline weights) of the
      frames upsampled to 128 px, each recording's mean removed, video dropout 0.5 (chosen on
      validation R²). Frames are shaded from the dimple's surface normal under a per-recording light,
      camera distance, gain and white balance; the accelerometer sees the IMU's own motion. The
      summary table gives the trivial baselines (training mean, ridge on IMU + modulus, ridge on 8 x 8
      grey frames) and the margin over the strongest, paired by fold, beside the pooled out-of-fold
      value; the architectures table gives every task and tissue. Table II is tested paired over folds
      against the pre-registered reference (`tables.reference`). Run-to-run noise per fold is large
      enough that the order of architectures close to one another does not hold beyond it.

      In the studies pipeline, outside `make repro`: Table II's random-init backbones
      (`dvc repro studies/dvc.yaml:palpation_backbones`), Tables III (ablation: without modulus, IMU,
      video) and IV (unseen tissue, three-axis forces; a mixed model with operator as random
      intercept) in `studies/reports/palpation_studies/` (`dvc repro studies/dvc.yaml:palpation_studies`),
      and the data-scaling study, with and without video, in
      `studies/reports/palpation/data_scaling.{md,png}` (`dvc repro studies/dvc.yaml:data_scaling@palpation`).
    reports:
      - file: reports/palpation_tables/palpation_table2/table2_architectures_summary.md
        title: Table II, overall, with the trivial baselines
      - file: reports/palpation_tables/palpation_table2/table2_architectures.md
        title: Table II, per task and tissue

  - name: suture
    title: Suture results
    summary: suture tensile force on unseen camera views (Tables 1 and 2, error against the view)
    intro: |
      Default size: 72 + 40 simulated sequences, 48 x 64 frames at 10 Hz, encoder width 0.25; trained
      on the views 75 / 60 / 45 deg, tested on the other views. See
      [the suture family](../families/suture.md) for the simulator, the models and the protocols.

      RMSE in N. The best row and the strongest baseline are both chosen on the validation RMSE
      (validation sequences of the training views, never the test views: the "val RMSE (selection)"
      column); the margin over the ridge on the tool position is paired over the test views. One fold
      and one seed: the fold's training is deterministic for one code version, but each code change
      moves the random streams, and the spread between seeds can be as large as the margin.
      Comparison network 3 is its own experiment (`suture_comparison3`) on the same folds, joined
      into the tables (`dataset.report_joined`). Stage 2 gets the tool position and its displacement
      since the grasp, weighted as much as the frozen features; this change was made after seeing the
      first version's unseen-view figure, so the figures are not blind: the blind test set
      (`python train.py experiment=suture_table1_blind`, then
      `python evaluate.py dataset=suture mode=blind`) is not in `make repro`. The ImageNet Lite0
      encoder rows (`dvc repro studies/dvc.yaml:suture_imagenet`) and the data-scaling study
      (`studies/reports/suture/data_scaling.{md,png}`) are in the studies pipeline.

      Paper: 0.0758 vs 0.0816 / 0.1005 / 0.4055 N.
    reports:
      - file: reports/suture_tables/suture_table1/table2_methods_views.md
        title: Table 2, methods x unseen views
      - file: reports/suture_tables/suture_table1/table1_skins_conditions.md
        title: Table 1, skins x conditions
      - file: reports/suture_tables/suture_table1/error_vs_view.png
        title: Error against the distance from the nearest training view

  - name: endovascular
    title: Endovascular results
    summary: guidewire navigation offline and in the closed loop (Table 1, case III, recoveries, DAgger)
    intro: |
      Default size: 90 simulated demonstrations, 64 x 64 tip view, coarse physics; the networks are
      trained on phantom instances 1-3 and tested on instance 0 of every kind, the phantoms the closed
      loop drives. See [the endovascular family](../families/endovascular.md) for the physics, the
      phantoms, the models, the closed loop and DAgger.

      Offline: action accuracy over the 5 actions of every test decision on the held-out phantoms,
      force mode over every 90 Hz window, against the majority action and the force threshold; the
      force-mode CNN's cut on its log-odds tuned on the validation windows. The offline table over
      every held-out phantom (leave one phantom out) is in the studies pipeline
      (`dvc repro studies/dvc.yaml:endovascular_logo`).

      Closed loop: success = the target within 100 s of robot time; episodes on common random
      numbers (the counts per condition in the footnotes); Wilson 95 % intervals. The expert in the
      loop is the stateful planner with its own habits (it pushes on into a plaque for `react_after`
      actions before it avoids): it is the demonstrator, not a ceiling in case III. Yang's fixed
      sequence is generated by the expert on the test phantom itself, an oracle. The case-data rows
      of Table 1 (each case group's own networks, and the CNN actions with the force threshold in
      case III) are the studies pipeline's `endovascular_case_data`
      (`studies/reports/endovascular_case_data/`).

      DAgger: the round of highest validation success is kept (selected on validation only; the test
      phantoms are never rolled out). The validation phantoms also host training demonstrations of
      the fold (its validation split is by recording): a noisy selection signal on few episodes. The
      closed loop moves with the training run more than the intervals of one run show: training seeds
      are what a next study should vary.

      Paper: Table 1 SR 80-96 % for the CNN, case III 90.5 %, AOT 55.4 s, 53 of 61 recoveries.
    reports:
      - file: reports/endovascular/endovascular_table1/offline_accuracy.md
        title: Offline accuracy on the held-out phantoms
      - file: reports/endovascular_navigation/summary.md
        title: Closed loop, cases I + II and case III
      - file: reports/endovascular_navigation/table1.md
        title: Table 1, per start
      - file: reports/endovascular_navigation/case3.md
        title: Case III
      - file: reports/endovascular_navigation/recoveries.md
        title: Recoveries from wrong branches
      - file: reports/endovascular_dagger/dagger_curve.md
        title: DAgger rounds
      - file: reports/endovascular_dagger/dagger_curve.png
        title: DAgger curve
      - file: reports/endovascular_navigation/case3_operating_times.png
        title: Case III operating times
      - file: reports/endovascular_navigation/fig9_trajectories.png
        title: Trajectories (Fig. 9 style)
      - file: reports/endovascular_navigation/fig10_force.png
        title: Force traces (Fig. 10 style)
