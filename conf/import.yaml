# Root config of `python -m datasets.import_recordings`: turn raw recordings into a store.
defaults:
  - paths: default
  - dataset: scleral
  - importer: scleral_text
  - _self_
size: default
name: import
dataset:
  run_name: ${name}   # no model here
hydra:
  job:
    chdir: false
  run:
    dir: outputs/import/${now:%Y-%m-%d_%H-%M-%S}
