"""Schemas: which channels a family's recordings carry, with shapes, dtypes and units."""

from __future__ import annotations

from dataclasses import dataclass

from core.errors import UnknownNameError

SCHEMA_VERSION = 1

_SCHEMAS: dict[str, "FamilySchema"] = {}


@dataclass(frozen=True)
class ChannelSpec:
    """One channel of a recording.

    ``shape`` is the per-sample shape (the leading time axis is implicit; 0 = any size, e.g. the
    frame size of a video); ``kind`` is a numpy
    dtype kind ('f' float, 'u' unsigned int, 'i' int); ``unit`` and ``rate_hz`` go to attributes.
    ``frame`` channels (images) are chunked one sample per chunk for fast random access.
    ``clock`` names the time channel this channel is sampled on ('' = the schema's time channel):
    channels of one clock share a length, channels of different clocks need not.
    """

    name: str
    shape: tuple[int, ...]
    kind: str = "f"
    unit: str = ""
    required: bool = True
    frame: bool = False
    dtype: str = "float32"
    clock: str = ""


@dataclass(frozen=True)
class FamilySchema:
    """The contract of one family's store: its channels and the manifest columns protocols use."""

    family: str
    channels: tuple[ChannelSpec, ...]
    manifest_columns: tuple[str, ...]
    time_channel: str = "time"
    version: int = SCHEMA_VERSION
    description: str = ""

    def channel(self, name: str) -> ChannelSpec:
        for spec in self.channels:
            if spec.name == name:
                return spec
        raise UnknownNameError(f"family '{self.family}' has no channel '{name}'")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.channels)

    def clock_of(self, spec: ChannelSpec) -> str:
        """The time channel ``spec`` is sampled on."""
        return spec.clock or self.time_channel


def register_schema(schema: FamilySchema) -> FamilySchema:
    """Make ``schema`` known to the reader by its family name."""
    _SCHEMAS[schema.family] = schema
    return schema


def get_schema(family: str) -> FamilySchema:
    """The registered schema of ``family``; KeyError listing the known ones otherwise (a family's
    ``schema`` module registers it on import: ``datasets.plugins.load_schema``)."""
    if family not in _SCHEMAS:
        raise UnknownNameError(f"unknown family '{family}': no schema registered; known: {sorted(_SCHEMAS)}")
    return _SCHEMAS[family]


def is_registered(family: str) -> bool:
    return family in _SCHEMAS
