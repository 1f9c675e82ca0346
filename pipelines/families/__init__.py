"""Family adapters: what the generic fold loop asks of a family (store, data, model, evaluation).
Importing this package registers the built-in families."""

from models.registry import Registry

FAMILIES: Registry = Registry("family")

from pipelines.families import palpation, perforation, scleral  # noqa: E402,F401
