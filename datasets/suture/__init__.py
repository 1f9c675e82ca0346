"""The suture family's data: store schema, physics of the thread tension, renderer, simulator,
importer and fold datamodule (papers/suture-tensile-force)."""
