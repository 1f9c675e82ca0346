"""Store schema of the scleral family (200 Hz FBG force-sensing tool recordings)."""

from __future__ import annotations

from datasets.store.schema import ChannelSpec, FamilySchema, register_schema

SCLERAL_SCHEMA = register_schema(
    FamilySchema(
        family="scleral",
        channels=(
            ChannelSpec("time", (), unit="s", dtype="float64"),
            ChannelSpec("force", (2,), unit="mN"),  # scleral force Fx, Fy from Eq. 5-7 (or imported)
            ChannelSpec("fbg", (2, 3), unit="pm", required=False),  # raw wavelength shifts, segment x fibre
            ChannelSpec("force_true", (2,), unit="mN", required=False),  # simulator ground truth
            ChannelSpec("depth", (), unit="mm", required=False),  # insertion depth of the tool
            # simulator only, privileged (the oracle's): lapse time left s, lapse drift vx, vy mm/s,
            # misalignment x, y mm, its slow creep part x, y mm
            ChannelSpec("sim_state", (7,), unit="s | mm/s | mm/s | mm | mm | mm | mm", required=False),
        ),
        manifest_columns=("user", "trial", "condition", "sample_rate_hz", "source"),
        description="Scleral force of vessel-following trials; one recording per trial.",
    )
)
