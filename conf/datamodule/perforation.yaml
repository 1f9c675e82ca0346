# The perforation fold datamodule (chosen with the dataset); the adapter adds the store, the fold's
# recording ids, the task spec (labels, the model's window) and the front-end parameters.
_target_: datasets.perforation.datamodule.PerforationDataModule
_partial_: true
fit_impedance: ${dataset.front_end.fit_impedance}
fit_scale: ${dataset.front_end.fit_scale}
fit_rest_plane: ${dataset.front_end.fit_rest_plane}
contact_force_N: ${dataset.front_end.contact_force_N}
batch_size: ${dataset.loader.batch_size}
eval_batch_size: ${dataset.loader.eval_batch_size}
num_workers: ${dataset.loader.num_workers}
train_features: ${dataset.features.train}
