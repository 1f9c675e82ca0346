# Parameters of `dvc repro` (the chain in dvc.yaml). The Hydra configs in conf/ hold the rest.
size: default          # simulator scale: smoke | default | paper
replay_reps: 5         # repetitions per user and condition in the closed-loop replay
replay_users: U1,U2,U3,U4,U5
train_overrides: ""    # extra Hydra overrides for every train stage, e.g. "trainer.max_epochs=3"
