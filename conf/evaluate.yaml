# Root config of evaluate.py. The family's modes and their settings (studies, checkpoints) are in
# conf/studies/<dataset>.yaml, chosen with the dataset.
defaults:
  - paths: default
  - dataset: scleral
  - tracking: sqlite
  - optional studies: ${dataset}
  - _self_
  - experiment: null

mode: tables       # one of the family's reports (its adapter's `reports`; docs/running.md lists them)
size: default
seed: 0
# torch's intra-op threads: 1 gives the same numbers on every machine (pipelines.trainer.set_torch_threads);
# null = one per core
torch_threads: 1
resume: true       # a study interrupted mid-way continues from its episode journal (false: start afresh)
progress: null     # progress bar over a study's episodes: null = when stderr is a terminal (never in a redirected log), true / false
workers: 2         # processes a closed-loop study runs its episodes in (forked; the records do not depend on it)
name: ${dataset.name}_${mode}
dataset:
  run_name: ${name}   # no model here: the dataset's run name (used by train.py) is this run's name

# mode=export: the checkpoint's online predictor as TorchScript + ONNX with a JSON manifest (pipelines/export.py)
checkpoint:
  path: ???          # the checkpoint to export (a family's studies may give a default: ??? never overrides it)
export:
  dir: null          # default: <checkpoint folder>/export
  opset: 17          # ONNX opset of torch.onnx.export (dynamo=False)
  steps: 360         # time steps of a sequence model's example input (the axis stays dynamic)

tables:
  # parent runs (experiment names) in table order; null = every completed experiment
  experiments: ${dataset.report_experiments}
  # the training runs' report folders (<experiment>/<fold>/predictions.csv, ...): conf/train.yaml's paths.run_dir
  runs_dir: ${paths.root}/reports/${dataset.family}

hydra:
  job:
    chdir: false
    config:
      override_dirname:   # the sweep job's part of paths.run_key: what does not change the computation is left out
        exclude_keys: [paths.root, tracking.uri, tracking.artifact_location, trainer.enable_progress_bar, resume, progress, workers]
  run:
    dir: outputs/${name}/${now:%Y-%m-%d_%H-%M-%S}
