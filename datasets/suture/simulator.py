"""One simulated suture sequence: the pull's physics (``physics``), the tool position the robot
reports, the load cell, and the frames of the camera at the sequence's view angle (``render``),
all sampled on the camera's clock."""

from __future__ import annotations

import numpy as np

from core.errors import UnknownNameError
from datasets.suture.physics import PHYSICS_HZ, draw_pull, load_cell, simulate_pull, tool_positions
from datasets.suture.render import SutureRenderer, Viewing
from datasets.suture.schema import SKINS

# where the patch's stitch area sits in the robot's frame (mm); each application re-places the patch
ROBOT_ANCHOR_MM = (420.0, -60.0, 95.0)


def simulate_sequence(skin: str, condition: int, view_deg: float, target_n: float, seed: int, frame_hw: tuple[int, int],
                      rate_hz: float) -> tuple[dict[str, np.ndarray], dict]:
    """Channels (time, force, tool_pos, frames at ``rate_hz``) and manifest fields of one sequence."""
    if skin not in SKINS:
        raise UnknownNameError(f"unknown skin '{skin}'; valid: {', '.join(SKINS)}")
    rng = np.random.default_rng(seed)
    p = draw_pull(SKINS[skin], condition, target_n, rng)
    pull = simulate_pull(p, rng)
    anchor = np.asarray(ROBOT_ANCHOR_MM) + rng.uniform(-8.0, 8.0, 3) * np.array([1.0, 1.0, 0.25])
    pos = tool_positions(p, pull.travel_mm, anchor, rng)
    step = PHYSICS_HZ / rate_hz
    idx = np.round(np.arange(int(p.duration_s * rate_hz)) * step).astype(int)
    idx = idx[idx < len(pull.t)]
    viewing = Viewing.draw(view_deg, np.random.default_rng([seed, 0x5E7]))
    renderer = SutureRenderer(p, skin, viewing, frame_hw[0], frame_hw[1], texture_seed=int(rng.integers(2**31)))
    stitch_robot = anchor + np.array([p.stitch_mm[0], p.stitch_mm[1], 0.0])
    noise = np.random.default_rng([seed, 0xF7A])
    frames = np.stack([renderer.frame(float(pull.skin_mm[i]), pos[i] - stitch_robot + np.array([p.stitch_mm[0], p.stitch_mm[1], 0.0]),
                                      float(pull.slack_left_mm[i]), noise) for i in idx])
    channels = {"time": pull.t[idx], "force": load_cell(pull.tension_n[idx], rng).astype(np.float32),
                "tool_pos": pos[idx].astype(np.float32), "frames": frames}
    meta = {"skin": skin, "condition": int(condition), "view_deg": int(round(view_deg)), "target_n": float(target_n),
            "youngs_modulus_kpa": SKINS[skin], "duration_s": p.duration_s, "slack_mm": p.slack_mm, "knot_slip_mm": p.knot_slip_mm,
            "stiffness_n_per_mm": p.stiffness, "rate_hz": float(rate_hz), "seed": int(seed)}
    return channels, meta
