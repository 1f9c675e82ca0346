"""Small utilities that every layer (datasets, models, pipelines, benchmarks, the command lines) may
import and that import none of them: atomic file writes (``files``), the name -> builder registry
(``registry``) and the error types a user can fix, with how a command line reports them (``errors``)."""
