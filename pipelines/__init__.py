"""surgforce pipelines: protocols, fold loop, metrics, tracking, statistics, tables."""

from pipelines import job_key as _job_key  # noqa: F401  (registers the ${job_key:...} config resolver)
