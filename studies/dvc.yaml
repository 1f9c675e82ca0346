# Heavier studies, outside the default chain (`make repro` does not run them):  dvc repro studies/dvc.yaml
# Data scaling (pipelines/data_scaling.py): the main model and the strongest trivial baseline of a family's main
# table on 25 / 50 / 100 % of every fold's training recordings; one table and one figure per family, in
# studies/reports/<family>/ (the runs' checkpoints and reports in studies/runs/<family>/, mlflow as every run).
stages:
  data_scaling:
    foreach: [palpation, suture]
    do:
      wdir: ..
      cmd: python -m pipelines.data_scaling spec=conf/data_scaling/${item}.yaml size=${size} train=true
      deps:
        - data/${item}_${size}.h5
        - train.py
        - datasets
        - models
        - pipelines
        - conf
      outs:
        - studies/runs/${item}
        - studies/reports/${item}
