"""Store schema of the tiny family: time, input x, response y."""

from __future__ import annotations

from datasets.store.schema import ChannelSpec, FamilySchema, register_schema

TINY_SCHEMA = register_schema(
    FamilySchema(
        family="tiny",
        channels=(ChannelSpec("time", (), unit="s", dtype="float64"), ChannelSpec("x", ()), ChannelSpec("y", ())),
        manifest_columns=("subject", "source"),
        description="A test family: y = tanh(2 x) + 0.3 x + noise.",
    )
)
