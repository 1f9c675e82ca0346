# Another protocol run once per variant; the experiment gives the whole base protocol (protocol.base: {name: ..., ...})
# and the variants (name: {overrides: [...], protocol: optional replacement}). See variants_kfold_balanced for one with a base.
name: variants
base: ???
variants: {}
