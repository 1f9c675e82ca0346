"""Store schema of the perforation family (1 kHz tip force and pushing depth of one demonstration)."""

from __future__ import annotations

from datasets.store.schema import ChannelSpec, FamilySchema, register_schema

PERFORATION_SCHEMA = register_schema(
    FamilySchema(
        family="perforation",
        channels=(
            ChannelSpec("time", (), unit="s", dtype="float64"),
            ChannelSpec("force", (), unit="N"),  # measured axial tip force (strain gauges)
            ChannelSpec("depth", (), unit="mm", dtype="float64"),  # pushing depth / axial displacement
            ChannelSpec("velocity", (), unit="mm/s", required=False),  # robot-reported velocity, when logged
            ChannelSpec("force_true", (), unit="N", required=False),  # simulator ground truth
            # importer only: 1-based attempt (squeeze / push cycle) of each sample; negative = excluded (a clipped attempt)
            ChannelSpec("attempt", (), kind="i", dtype="int32", required=False),
        ),
        # perforation_index: first sample at or after the perforation instant (samples before it are
        # the pre-perforation part); f_p: force at perforation (N); perforation_source: how it was found.
        manifest_columns=("demonstration", "operator", "f_p", "perforation_index", "perforation_source", "sample_rate_hz", "source"),
        description="Axial pushes into a membrane ending in a perforation; one recording per demonstration.",
    )
)
