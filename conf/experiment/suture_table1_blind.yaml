# @package _global_
# The blind figure: suture_table1 once more, on a fresh test set drawn after the method was fixed
# (dataset.simulate.test_seed: new test sequences of the same views, skins, conditions and targets; the
# training and validation sequences, the models and their seeds are exactly suture_table1's). Its own
# store, simulated on first use. Run once:
#   python train.py experiment=suture_table1_blind
#   python evaluate.py dataset=suture mode=blind     # its RMSE beside suture_table1's original test figure
defaults:
  - base/suture

name: suture_table1_blind
dataset:
  store: ${paths.data_dir}/blind/suture_${size}.h5   # its own store (a subfolder: the same file name as the original)
  simulate:
    test_seed: 20261215
