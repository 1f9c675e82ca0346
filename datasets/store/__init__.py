"""The recording store: schema, validating reader, atomic writer."""

from core.errors import DataValidationError
from datasets.store.reader import RecordingStore, open_store
from datasets.store.schema import ChannelSpec, FamilySchema, get_schema, register_schema
from datasets.store.writer import StoreWriter, manifest_csv_path

__all__ = [
    "ChannelSpec", "DataValidationError", "FamilySchema", "RecordingStore", "StoreWriter",
    "get_schema", "manifest_csv_path", "open_store", "register_schema",
]
