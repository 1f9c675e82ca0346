# Perforation demonstrations, one file per demonstration (datasets/perforation/importer.py).
#   python -m datasets.import_recordings dataset=perforation importer=perforation importer.files='raw/perforation/*.csv'
family: perforation
files: raw/perforation/*.csv    # a glob
out: ${paths.data_dir}/perforation_imported.h5
settings:
  format: text                  # text | hdf5
  delimiter: ","
  header: true                  # false: columns are 0-based indices
  time_format: s                # s | ms | us, or a strftime pattern (text)
  force_scale: 1.0              # factor to N
  depth_scale: 1.0              # factor to depth_unit
  depth_unit: mm                # or another displacement, e.g. deg for a jaw angle
  velocity_scale: 1.0
  filename_pattern: "(?P<operator>[^_]+)_(?P<demonstration>\\d+)"
  defaults: {operator: O1}
  columns:                      # names or indices (text), dataset paths (hdf5); null = absent
    time: time
    force: force
    depth: depth
    velocity: null
    perforation: null           # a marker column (first non-zero sample = first after the tear); null: detect from the force drop
  detection:                    # used when no perforation column is mapped
    drop_fraction: 0.5
    window_ms: 20
    min_peak_N: 0.5
    median_samples: 5
