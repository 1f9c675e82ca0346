"""Store schema of the suture family: one clock (the camera's), per frame the load cell's tensile
force, the robot's tool-tip position and the RGB frame (stored JPEG by the simulator's default)."""

from __future__ import annotations

from datasets.store.schema import ChannelSpec, FamilySchema, register_schema

SKINS = {"Skin1": 387.23, "Skin2": 68.26}          # elastic modulus, kPa (the paper, Sec. 3.2)
CONDITIONS = (1, 2)                                 # 1: start of a stitch, 2: end of a stitch (knot tightening)
TRAIN_VIEWS = (75, 60, 45)                          # camera angle on the rail, deg (the paper's training views)
TEST_VIEWS = (90, 85, 80, 70, 65, 55, 50, 40, 35, 30)

SUTURE_SCHEMA = register_schema(
    FamilySchema(
        family="suture",
        channels=(
            ChannelSpec("time", (), unit="s", dtype="float64"),          # frame clock
            ChannelSpec("force", (), unit="N"),                          # load cell: suture tensile force
            ChannelSpec("tool_pos", (3,), unit="mm"),                    # tool tip in the robot's frame
            ChannelSpec("frames", (0, 0, 3), kind="u", unit="RGB", frame=True, dtype="uint8"),
        ),
        # sequence: the physical pull (two cameras filming one pull give two recordings of one sequence)
        manifest_columns=("sequence", "skin", "condition", "view_deg", "target_n", "youngs_modulus_kpa", "source"),
        description="Suture pulls: camera frames, tool-tip position and load-cell tension per frame.",
    )
)
