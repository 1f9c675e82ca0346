# All paths are relative to the repository root (the working directory).
root: .
data_dir: ${paths.root}/data
checkpoint_dir: ${paths.root}/checkpoints/${name}
report_dir: ${paths.root}/reports/${name}
metrics_file: ${paths.root}/reports/metrics/${name}.json
