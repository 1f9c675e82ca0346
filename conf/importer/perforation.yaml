# Perforation demonstrations, one file per demonstration (datasets/perforation/importer.py).
#   python -m datasets.import_recordings dataset=perforation importer=perforation 'importer.files=[raw/perforation/*.csv]'
family: perforation
files: [raw/perforation/*.csv]  # a glob or a list of globs ('**' recursive)
exclude: []                     # globs (whole path or file name) to leave out, e.g. ['*_calib.csv']
out: ${paths.data_dir}/perforation_imported.h5
settings:
  format: text                  # text | hdf5
  # text layout (datasets.store.tabular.TextFormat)
  delimiter: ","                # one character, or whitespace (runs of blanks / tabs)
  header: true                  # false: columns are 0-based indices
  comment: "#"                  # lines starting with it are skipped (blank lines always are); null keeps every line
  strip_trailing: ""            # characters stripped from the end of every line, e.g. "\\" for a logger's trailing backslash
  time_format: s                # s | ms | us, or a strftime pattern (text)
  force_scale: 1.0              # factor to N
  depth_scale: 1.0              # factor to depth_unit
  depth_unit: mm                # or another displacement, e.g. deg for a jaw angle
  velocity_scale: 1.0
  # every named group becomes a manifest column, e.g. "(?P<operator>[^_]+)_(?P<demonstration>\\d+)_(?P<tissue>[a-z]+)"
  filename_pattern: "(?P<operator>[^_]+)_(?P<demonstration>\\d+)"
  # recording id; null: <operator>-D<demonstration:03d> plus -<value> of every other named group (ids must be unique)
  id_format: null
  defaults: {operator: O1}      # metadata of every file (a file-name field overrides), e.g. {perforated: no} for a folder of intact trials
  # a metadata field (file-name group or default) that declares whether a recording has a perforation:
  # one of event_free_values -> event-free (perforation_source none_declared); any other value -> must have one
  declared_field: perforated
  event_free_values: ["no", "none", "false", "0", "intact", "nocut", "no_cut", "notissue", "no_tissue", "event_free"]
  columns:                      # names or indices (text), dataset paths (hdf5); null = absent
    time: time
    force: force
    depth: depth
    velocity: null
    perforation: null           # a marker column (first non-zero sample = first after the tear; all zero = no perforation); null: detect
  detection:                    # used when no perforation column is mapped and nothing is declared
    drop_fraction: 0.5          # a drop of 50 % of the peak ...
    window_ms: 20               # ... within 20 ms
    min_peak_N: 0.5             # the peak at least 0.5 N ...
    min_peak_fraction: 0.5      # ... and at least 50 % of the trace's largest (median-filtered) force
    median_samples: 5
    # a tear, not a release: over the drop the displacement must advance or hold; a retraction of more than
    # retract_fraction x the trace's displacement range (the tool backs off, the jaws open) makes it a release
    retract_fraction: 0.02
    advance_sign: 1             # 1: the displacement grows as the tool pushes in; -1 e.g. for a jaw angle that shrinks as the jaws close
    choose: largest             # first | largest (drop) when several candidates (a warning and detection_warning say so); none: no detection
    require_event: false        # true: a file where no drop qualifies is an error instead of an event-free recording (none_detected)
