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
  column_names: null            # a headerless file's column names, e.g. [t, fz, jaw]: columns below then map them by name
  allow_truncated_last_line: false   # a cut-off last line (no line end, too few fields) is refused with its line number; true: dropped, warned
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
  # a metadata field naming the attempt that ends in the cut-through: 1-based (negative from the end), last, or one of
  # event_free_values (none: no attempt cuts through); every other attempt is event-free by declaration,
  # e.g. "(?P<operator>[^_]+)_(?P<demonstration>\d+)_a(?P<event_attempt>-?\w+)" for O1_07_a14.csv
  attempt_field: event_attempt
  event_free_values: ["no", "none", "false", "0", "intact", "nocut", "no_cut", "notissue", "no_tissue", "event_free"]
  # attempts (squeeze / push cycles) from the displacement (advance_sign x depth): the store's attempt channel,
  # n_attempts in the manifest, one row per attempt in the import report <out>.attempts.csv
  attempts:
    segment: true               # false: the whole recording is one attempt
    min_excursion: 0.25         # a cycle rises and falls back by 25 % of the recording's displacement range ...
    min_excursion_abs: null     # ... or by this much in depth_unit (replaces the share), e.g. 2.0 (deg)
    min_steps: 4                # never less than 4 quantisation steps of the displacement (depth_step in the manifest)
    rest_fraction: 0.1          # the boundary: the middle of the rest (within 10 % of the excursion of the lowest point)
  # a force sensor clipping at its range: runs of identical values at the level (manifest: saturated_samples,
  # saturated_share, saturated_ranges, saturation_action, excluded_attempts, f_p_clipped)
  saturation:
    action: mark                # refuse (stop, naming file, attempt, times) | mark (keep, warn) | exclude (the clipped attempts
                                # give no training / evaluation sample; one that clips before its own cut-through is refused)
    level_N: null               # the sensor's range in N (after force_scale); null: the recording's largest force
    min_run_ms: 5               # at least 5 ms at the level ...
    tolerance_N: 0.0            # ... within this of it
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
    min_peak_fraction: 0.5      # ... and at least 50 % of its attempt's largest (median-filtered) force
    median_samples: 5
    # a tear, not a release: over the drop the displacement must advance or hold; a retraction of more than the
    # release tolerance (the tool backs off, the jaws open) makes it a release. The tolerance (release_tolerance in the
    # manifest) is the largest of retract_fraction x the recording's displacement range, retract_tolerance (depth_unit)
    # and retract_steps quantisation steps, so one count of a quantised jaw signal is never an opening
    retract_fraction: 0.02
    retract_tolerance: null     # e.g. 0.5 (deg)
    retract_steps: 3
    advance_sign: 1             # 1: the displacement grows as the tool pushes in; -1 e.g. for a jaw angle that shrinks as the jaws close
    # last: the largest tear of the final attempt (the last one whose force reaches min_peak_N); tear-like drops of earlier
    # attempts are not taken (events_elsewhere, a warning). first | largest: of any attempt. none: no detection.
    # Several candidates: a warning and detection_warning say so
    choose: last
    require_event: false        # true: a file where no drop qualifies is an error instead of an event-free recording (none_detected)
