# All paths are relative to the repository root (the working directory).
root: .
data_dir: ${paths.root}/data
# The key of this job's files and mlflow run name: the experiment name; in a multirun
# <name>/<overrides>, so the jobs of a sweep never share folders (pipelines/job_key.py).
run_key: ${job_key:${name}}
checkpoint_dir: ${paths.root}/checkpoints/${paths.run_key}
report_dir: ${paths.root}/reports/${paths.run_key}
metrics_file: ${paths.root}/reports/metrics/${paths.run_key}.json
