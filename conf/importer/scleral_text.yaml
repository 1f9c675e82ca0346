# Delimited text from an FBG interrogator, one file per trial (datasets/scleral/importer.py).
family: scleral
files: raw/scleral/*.csv        # a glob
out: ${paths.data_dir}/scleral_imported.h5
text:
  delimiter: ","
  header: true
  time_format: s                # s | ms | us, or a strftime pattern such as "%H:%M:%S.%f"
  wavelength_unit: nm           # nm | pm
  absolute_wavelengths: true    # subtract each FBG's mean over the first reference_samples
  reference_samples: 200
  force_unit_scale: 1.0         # only for force columns: factor to mN
  filename_pattern: "(?P<user>[^_]+)_(?P<trial>\\d+)"
  defaults: {condition: C0}
  columns:
    time: time
    # nine wavelengths: segment I fibres 1-3, segment II fibres 1-3, segment III fibres 1-3;
    # or give `force: [Fx, Fy]` instead of `fbg`
    fbg: [l11, l12, l13, l21, l22, l23, l31, l32, l33]
