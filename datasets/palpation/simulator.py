"""One simulated palpation recording: the operator's instrument motion, the indentation forces from
the local Young's modulus, the IMUs on the shafts and the endoscope frames, each at its own rate.

Causal chain (nothing is painted from the label): operator style and task -> tip trajectories ->
(a) indentation depth x local modulus -> force under the tissue; (b) shaft pivoting about the
trocar -> IMU specific force (the IMU's own acceleration less gravity), angular rate, magnetic field;
(c) the indented surface's geometry under the recording's own light and camera (drawn per recording)
-> frames showing the shaded dimple, the instruments and their shadows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from datasets.palpation.scene import OPERATORS, draw_viewing, tip_trajectories
from datasets.palpation.sensors import contact_forces, imu_readings, render_frames
from datasets.palpation.tissue import tissue_field


@dataclass(frozen=True)
class Rates:
    force_hz: float = 1000.0
    imu_hz: float = 500.0
    video_hz: float = 30.0


KINEMATICS_COLUMNS = tuple(f"{side}_{q}" for q in ("x", "y", "z", "vx", "vy", "vz") for side in ("left", "right"))
KINEMATICS_NOISE_MM = 0.05   # encoder noise of a robot's tool position (its own random stream)


def tool_kinematics(tips: dict[str, np.ndarray], rate_hz: float, rng: np.random.Generator) -> np.ndarray:
    """(T, 12) kinematics a robot logs of both tools at ``rate_hz``: measured tip positions (mm,
    encoder noise) and their velocities (mm/s, finite differences of the measured positions), in
    the order of ``KINEMATICS_COLUMNS``."""
    pos = {s: tips[s] + rng.normal(0.0, KINEMATICS_NOISE_MM, tips[s].shape) for s in ("left", "right")}
    vel = {s: np.gradient(pos[s], 1.0 / rate_hz, axis=0) for s in pos}
    cols = [q[s][:, i] for q in (pos, vel) for i in range(3) for s in ("left", "right")]
    return np.stack(cols, axis=1).astype(np.float32)


def simulate_recording(tissue: str, task: str, operator: str, duration_s: float, seed: int, frame_size: int = 32,
                       rates: Rates | None = None, kinematics: bool = False) -> tuple[dict[str, np.ndarray], dict]:
    """Channels (force clock 'time', 'imu_time', 'frame_time'; with ``kinematics`` also the tools'
    pose on 'kin_time', the IMU clock) and manifest fields of one recording. The kinematics come from
    their own random stream: the other channels are the same with or without them."""
    rates = rates or Rates()
    rng = np.random.default_rng(seed)
    field = tissue_field(tissue)
    tips = tip_trajectories(task, OPERATORS[operator], duration_s, rates.force_hz, rng)
    force = contact_forces(tips, field, rates.force_hz, rng)
    n = len(force)
    t = np.arange(n) / rates.force_hz
    step_imu = int(round(rates.force_hz / rates.imu_hz))
    channels: dict[str, np.ndarray] = {"time": t, "force": force}
    channels["imu_time"] = t[::step_imu]
    for side in ("left", "right"):
        tip = tips[side][::step_imu]
        channels[f"imu_{side}"] = imu_readings(tip, side, rates.imu_hz, rng)
    # frames at exactly video_hz: the force-clock sample nearest to each frame instant
    idx = np.minimum(n - 1, np.round(np.arange(int(duration_s * rates.video_hz)) * rates.force_hz / rates.video_hz).astype(int))
    channels["frame_time"] = t[idx]
    # the camera and light of this recording, from their own stream (the motion and forces do not change with them)
    viewing = draw_viewing(np.random.default_rng([seed, 0x7153]))
    channels["frames"] = render_frames({s: tips[s][idx] for s in tips}, field, frame_size, rng, viewing)
    if kinematics:
        step = int(round(rates.force_hz / rates.imu_hz))
        channels["kin_time"] = t[::step]
        channels["kinematics"] = tool_kinematics({s: tips[s][::step] for s in tips}, rates.imu_hz, np.random.default_rng([seed, 0x4B1E]))
    meta = {"operator": operator, "tissue": tissue, "task": task, "youngs_modulus_kpa": field.mean_kpa, "force_axes": 3,
            "camera_distance_mm": viewing.camera_distance_mm, "light_zenith_deg": float(np.degrees(viewing.light_zenith_rad)),
            "has_video": True, "has_imu": True, "duration_s": float(duration_s), "seed": int(seed),
            "force_rate_hz": rates.force_hz, "imu_rate_hz": rates.imu_hz, "video_rate_hz": rates.video_hz, "frame_size": frame_size}
    if kinematics:
        meta.update(has_kinematics=True, kinematics_columns=" ".join(KINEMATICS_COLUMNS))
    return channels, meta
