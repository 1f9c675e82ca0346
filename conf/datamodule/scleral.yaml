# The scleral fold datamodule (chosen with the dataset); the adapter adds the store, the fold's
# recording ids and the task spec (labels, windows) from dataset.label / dataset.window.
_target_: datasets.scleral.datamodule.ScleralWarningDataModule
_partial_: true
batch_size: ${dataset.loader.batch_size}
shuffle: ${dataset.loader.shuffle}
num_workers: ${dataset.loader.num_workers}
eval_batch_size: ${dataset.loader.eval_batch_size}
