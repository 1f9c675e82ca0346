# All paths are relative to the repository root (the working directory).
root: .
data_dir: ${paths.root}/data
# The key of this job's files and mlflow run name: the experiment name; in a multirun
# <name>/<overrides>, so the jobs of a sweep never share folders (pipelines/job_key.py).
run_key: ${job_key:${name}}
# A job's folder below checkpoints/, reports/ and reports/metrics/: the run key; a training run's
# <family>/<run key> (conf/train.yaml), so one family's runs share one folder (one DVC output a family).
run_dir: ${paths.run_key}
checkpoint_dir: ${paths.root}/checkpoints/${paths.run_dir}
report_dir: ${paths.root}/reports/${paths.run_dir}
metrics_file: ${paths.root}/reports/metrics/${paths.run_dir}.json
# the metrics file's headline keys (the table's columns), the file `dvc metrics` reads (pipelines/metrics_files.py)
headline_file: ${paths.root}/reports/metrics/headline/${paths.run_dir}.json
