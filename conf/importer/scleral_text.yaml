# Delimited text from an FBG interrogator, one file per trial (datasets/scleral/importer.py).
#   python -m datasets.import_recordings importer.files='[raw/scleral/*.csv,raw/scleral/extra/*.txt]' \
#       'importer.exclude=[*_calib*]' importer.out=data/scleral_lab.h5
family: scleral
files: raw/scleral/*.csv        # a glob or a list of globs / paths (** recursive)
exclude: null                   # a glob or a list of globs (matched on the path and on the file name) to leave out
out: ${paths.data_dir}/scleral_imported.h5
text:
  delimiter: ","                # one character, or whitespace (runs of blanks / tabs)
  header: true                  # false: columns are 0-based indices
  comment: "#"                  # lines starting with it are skipped (blank lines always are); null keeps every line
  strip_trailing: ""            # characters stripped from the end of every line, e.g. "\\" for a trailing backslash
  time_format: s                # s | ms | us, or a strftime pattern such as "%H:%M:%S.%f"
  wavelength_unit: nm           # nm | pm
  absolute_wavelengths: true    # subtract each FBG's mean over the first reference_samples
  reference_samples: 200
  force_unit_scale: 1.0         # only for force columns: factor to mN
  # every named group becomes a manifest column (e.g. "(?P<user>[^_]+)_(?P<trial>\\d+)_(?P<speed>[a-z]+)");
  # the id is <user>-T<trial:03d> plus -<value> of every other group, unless id_format says otherwise
  filename_pattern: "(?P<user>[^_]+)_(?P<trial>\\d+)"
  id_format: null               # e.g. "{user}-{speed}-T{trial:03d}"
  defaults: {condition: C0}     # manifest fields a file name does not give
  columns:
    time: time
    # nine wavelengths: segment I fibres 1-3, segment II fibres 1-3, segment III fibres 1-3;
    # or give `force: [Fx, Fy]` instead of `fbg`
    fbg: [l11, l12, l13, l21, l22, l23, l31, l32, l33]
# The sample rate is each file's (1 / median time step), kept in the store; training converts every
# ms setting with it (dataset.sample_rate_hz stays null, or must agree). One store holds one rate.
