# Delimited text from an FBG interrogator, one file per trial (datasets/scleral/importer.py).
#   python -m datasets.import_recordings importer.files='[raw/scleral/*.csv,raw/scleral/extra/*.txt]' \
#       'importer.exclude=[*_calib*]' importer.out=data/scleral_lab.h5 importer.text.calibration=paper
family: scleral
files: raw/scleral/*.csv        # a glob or a list of globs / paths (** recursive)
exclude: null                   # a glob or a list of globs (matched on the path and on the file name) to leave out
out: ${paths.data_dir}/scleral_imported.h5
text:
  delimiter: ","                # one character, whitespace (runs of blanks / tabs), or a regular expression (more than one
                                # character), e.g. "\\s*[:,]\\s*" for raw lines "12-03-04.123456: 1535.1, 1545.2 , ..."
  header: true                  # false: columns are 0-based indices (or column_names)
  column_names: null            # names of a headerless file's columns, e.g. [time, f1s1, f1s2, f1s3, f2s1, ...]
  line_pattern: null            # instead of a delimiter: a regex every line matches in full; its named groups are the columns
  comment: "#"                  # lines starting with it are skipped (blank lines always are); null keeps every line
  strip_trailing: ""            # characters stripped from the end of every line, e.g. "\\" for a trailing backslash,
                                # "\\}" for that and a lone closing } on the last line
  allow_truncated_last_line: false  # true: a last line cut off mid-line is dropped with a warning (default: refused)
  time_format: s                # s | ms | us, or a strftime pattern such as "%H:%M:%S.%f" (a time of day may pass midnight)
  wavelength_unit: nm           # nm | pm
  absolute_wavelengths: true    # subtract each FBG's mean over the first reference_samples
  reference_samples: 200        # the unloaded reference window; longer than a recording: refused
  channel_order: segment_major  # how columns.fbg lists the gratings: segment_major | fibre_major (checked against the bands)
  segment_bands_nm: null        # optional [low, high] nm of segment I, II[, III]'s gratings, e.g. [[1528, 1538], [1540, 1550], [1552, 1562]]
  # force from wavelengths needs it: paper (the paper's K_I, K_II, delta_l 4 mm: right only for the paper's tool),
  # or a YAML / JSON file with k_one, k_two (3 x 2, pm / (mN mm)) and delta_l_mm; null refuses a wavelength import
  calibration: null
  force_unit_scale: 1.0         # only for force columns: factor to mN
  # every named group becomes a manifest column (e.g. "(?P<user>[^_]+)_(?P<trial>\\d+)_(?P<speed>[a-z]+)");
  # the id is <user>-T<trial:03d> plus -<value> of every other group, unless id_format says otherwise
  filename_pattern: "(?P<user>[^_]+)_(?P<trial>\\d+)"
  id_format: null               # e.g. "{user}-{speed}-T{trial:03d}"
  # manifest fields a file name does not give (null: none); a file-name field wins; never part of the default id
  defaults: {user: null, trial: null, condition: C0, speed: null}
  columns:
    time: time
    # nine wavelengths in channel_order (segment_major: segment I fibres 1-3, segment II fibres 1-3, segment III
    # fibres 1-3; segment III is not stored, the manifest's dropped_columns names it); or `force: [Fx, Fy]` instead
    fbg: [l11, l12, l13, l21, l22, l23, l31, l32, l33]
# The sample rate is each file's (1 / median time step), kept in the store; training converts every
# ms setting with it (dataset.sample_rate_hz stays null, or must agree). One store holds one rate.
