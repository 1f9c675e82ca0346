"""Store schema of the endovascular family: one recording = one demonstration (or one real
recording). Two clocks: the robot's decisions (one preprocessed image and one action label per
decision, ``step_time_s``) and the 90 Hz force sensor (``force_time_s``: operating force and its mode
label, 0 normal / 1 abnormal, from the simulator's physics events or an importer's labels)."""

from __future__ import annotations

from datasets.store.schema import ChannelSpec, FamilySchema, register_schema

ENDOVASCULAR_SCHEMA = register_schema(
    FamilySchema(
        family="endovascular",
        channels=(
            ChannelSpec("step_time_s", (), unit="s", dtype="float64"),                     # robot time of each decision
            ChannelSpec("frames", (0, 0), kind="u", unit="grey", frame=True, dtype="uint8"),  # network input before each action
            ChannelSpec("action", (), kind="i", unit="label 0..4", dtype="int64"),
            ChannelSpec("force_time_s", (), unit="s", dtype="float64", clock="force_time_s"),
            ChannelSpec("force", (), unit="N", dtype="float32", clock="force_time_s"),        # proximal operating force
            ChannelSpec("force_mode", (), kind="i", unit="0 normal / 1 abnormal", dtype="int8", clock="force_time_s"),
        ),
        time_channel="step_time_s",
        manifest_columns=("recording", "phantom", "phantom_kind", "phantom_index", "case", "style", "success", "duration_s"),
        description="Guidewire navigation demonstrations: per decision the preprocessed image and the action; 90 Hz operating force and force mode.",
    )
)
