# The tiny test family (tests/tiny_family): its code lives outside datasets/ and pipelines/families/.
name: tiny
family: tiny
package: tests.tiny_family                 # schema, generate
adapter: tests.tiny_family.adapter         # FAMILY
run_name: ${dataset.name}_${model.name}
optimize_metric: val/rmse_ridge.mean
report_experiments: null
store: ${paths.data_dir}/tiny_${size}.h5
simulate_if_missing: true
simulate: {seed: 0}
sizes:
  smoke: {recordings: 6, samples: 200}
  default: {recordings: 6, samples: 200}
  paper: {recordings: 12, samples: 400}
loader: {batch_size: 64}
