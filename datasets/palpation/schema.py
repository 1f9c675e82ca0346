"""Store schema of the palpation family: up to four clocks (force 1 kHz, IMU 500 Hz, video 30 Hz in the
simulation; tool kinematics at its own rate in an imported store)."""

from __future__ import annotations

from datasets.store.schema import ChannelSpec, FamilySchema, register_schema

IMU_CHANNELS = ("ax", "ay", "az", "gx", "gy", "gz", "mx", "my", "mz")

PALPATION_SCHEMA = register_schema(
    FamilySchema(
        family="palpation",
        channels=(
            ChannelSpec("time", (), unit="s", dtype="float64"),                  # force clock
            ChannelSpec("force", (3,), unit="N"),                                # Fx, Fy, Fz under the tissue
            ChannelSpec("imu_time", (), unit="s", dtype="float64", required=False, clock="imu_time"),
            ChannelSpec("imu_left", (9,), unit="m/s^2, rad/s, uT", required=False, clock="imu_time"),
            ChannelSpec("imu_right", (9,), unit="m/s^2, rad/s, uT", required=False, clock="imu_time"),
            # tool kinematics as a robot logs them: any named columns (position, orientation, velocity;
            # the manifest's kinematics_columns names them), on their own clock
            ChannelSpec("kin_time", (), unit="s", dtype="float64", required=False, clock="kin_time"),
            ChannelSpec("kinematics", (0,), unit="as logged", required=False, clock="kin_time"),
            ChannelSpec("frame_time", (), unit="s", dtype="float64", required=False, clock="frame_time"),
            ChannelSpec("frames", (0, 0, 3), kind="u", unit="RGB", required=False, frame=True, dtype="uint8", clock="frame_time"),
        ),
        # youngs_modulus_kpa: the sample's average modulus (NaN when not measured); force_axes: 1 or 3;
        # has_kinematics / kinematics_columns are written when present (a store without them has none)
        manifest_columns=("operator", "tissue", "task", "youngs_modulus_kpa", "force_axes", "has_video", "has_imu", "source"),
        description="60-s palpation recordings: endoscope video, two 9-axis IMUs and / or tool kinematics, three-axis force.",
    )
)
