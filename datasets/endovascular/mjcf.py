"""The MuJoCo model (MJCF text) of a phantom with a guidewire: static lumen walls, a floor and a
ceiling (the channel depth), plaques, the introducer sheath, and the guidewire as a
``<composite type="cable">`` (plugin ``mujoco.elasticity.cable``) with a J tip, fixed to a proximal
carriage that a slide joint (push / pull) and a hinge about the wire (rotate) move, each driven by a
position servo (the robot). MuJoCo works in metres here; the phantom is in mm.

MuJoCo 3.x is pinned (requirements.txt): 4.x drops ``<composite>``; the cable plugin, with its bend
and twist moduli on a chain of capsules, is the elastic rod the public guidewire benchmarks use.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from core.errors import UnknownNameError
from datasets.endovascular.phantom import Phantom

MM = 1e-3


@dataclass(frozen=True)
class PhysicsConfig:
    """Settings of the guidewire physics (``dataset.physics``; units in the names)."""

    shaft_bodies: int = 12            # capsules of the straight shaft
    tip_bodies: int = 4               # capsules of the J tip
    steps_per_sample: int = 3         # physics steps per 90 Hz force sample (timestep = 1 / (90 * this))
    sample_hz: float = 90.0
    solver: str = "Newton"
    iterations: int = 10
    wire_length_mm: float = 100.0
    wire_radius_mm: float = 0.45
    tip_length_mm: float = 7.2
    tip_angle_deg: float = 60.0
    bend_modulus_pa: float = 8e8
    twist_modulus_pa: float = 3e8
    density_kg_m3: float = 6500.0
    joint_damping: float = 2e-4       # N m s / rad on the cable's joints (quasi-static wire in blood)
    joint_armature: float = 1e-5      # kg m^2, keeps the stiff rod stable at the coarse timestep
    wall_friction: float = 0.35      # wire on the phantom wall (sliding); sets the operating force level
    plaque_friction: float = 0.35    # wire on a plaque (more friction tilts a J tip pressed on it up and over the crest)
    channel_depth_mm: float = 4.0
    wall_thickness_mm: float = 3.0
    wall_segment_mm: float = 3.0
    contact_timeconst_s: float = 0.008   # contact stiffness (>= 2 timesteps)
    sheath_radius_mm: float = 0.8
    push_kp_n_m: float = 1e4          # a stiff push drive (the robot's carriage follows its command) ...
    push_kv_n_s_m: float = 40.0
    push_max_lag_mm: float = 0.05     # ... whose set point stays this close to the carriage: no windup while it stalls,
                                      # the stall force is at most about kp * lag (0.5 N), a pull retracts at once
    carriage_mass_kg: float = 0.2     # heavy enough for the stiff drive to be stable at the coarse timestep
    rot_kp_nm_rad: float = 0.01
    rot_kv_nms_rad: float = 3e-4
    force_noise_n: float = 0.004      # force sensor noise (sd)
    target_radius_mm: float = 4.0
    # physics events -> the abnormal force mode
    block_window_s: float = 0.15      # window over which the tip's advance is compared with the robot's
    block_ratio: float = 0.3          # tip advance / commanded advance below this while pushing = blocked
    buckle_tilt_deg: float = 35.0     # a shaft capsule this far off every lumen's axis ...
    buckle_fold_deg: float = 25.0     # ... where the wire folds by this much between capsules (or stalls) = buckled
    plaque_force_n: float = 0.05      # tip-plaque normal force above this while pushing = obstacle contact
    wrong_branch_margin_mm: float = 3.0
    straight_tip_start: bool = True   # start with the J tip straightened (as out of the sheath); it springs back
    settle_s: float = 0.3             # untimed settling after a reset

    @property
    def timestep_s(self) -> float:
        return 1.0 / (self.sample_hz * self.steps_per_sample)

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any] | "PhysicsConfig" | None) -> "PhysicsConfig":
        """From ``dataset.physics``: flat keys, or ``resolution`` picking one of ``resolutions`` whose
        keys override the flat ones. Unknown keys are an error naming them."""
        if cfg is None:
            return cls()
        if isinstance(cfg, PhysicsConfig):
            return cfg
        d = dict(cfg)
        res = d.pop("resolution", None)
        table = dict(d.pop("resolutions", {}) or {})
        if res is not None:
            if res not in table:
                raise UnknownNameError(f"dataset.physics.resolution '{res}' is not one of resolutions: {sorted(table)}")
            d.update(dict(table[res]))
        known = {f.name: f.type for f in fields(cls)}
        extra = set(d) - set(known)
        if extra:
            raise UnknownNameError(f"dataset.physics: unknown keys {sorted(extra)}; valid: {sorted(known)}")
        out = {}
        for k, v in d.items():
            default = getattr(cls, k)
            out[k] = (str(v).lower() in ("1", "true", "yes")) if isinstance(default, bool) else type(default)(v)
        return cls(**out)


def wire_vertices(p: PhysicsConfig) -> np.ndarray:
    """Rest shape (n, 3) m of the wire in the carriage frame: a straight shaft along +x, then the J
    tip turning by ``tip_angle_deg`` towards +y over ``tip_length_mm``."""
    shaft = (p.wire_length_mm - p.tip_length_mm) * MM
    pts = [np.array([x, 0.0, 0.0]) for x in np.linspace(0.0, shaft, p.shaft_bodies + 1)]
    seg = p.tip_length_mm * MM / p.tip_bodies
    dh = np.deg2rad(p.tip_angle_deg) / p.tip_bodies
    h, q = 0.0, pts[-1].copy()
    for _ in range(p.tip_bodies):           # each tip capsule turns by dh; its direction is the mid-turn heading
        h += dh
        q = q + seg * np.array([np.cos(h - 0.5 * dh), np.sin(h - 0.5 * dh), 0.0])
        pts.append(q.copy())
    return np.asarray(pts)


def _offset(points: np.ndarray, dist: np.ndarray) -> np.ndarray:
    t = np.gradient(points, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    return points + dist[:, None] * np.stack([-t[:, 1], t[:, 0]], axis=1)


def _box(a: np.ndarray, b: np.ndarray, thick: float, half_h: float, cls: str = "wall") -> str:
    """A box (metres) between points a, b (mm) of the inner wall face, ``thick`` mm outward normal n."""
    c = 0.5 * (a + b)
    d = b - a
    length = float(np.linalg.norm(d))
    ang = float(np.arctan2(d[1], d[0]))
    return (f'<geom class="{cls}" type="box" size="{0.5 * length * MM + 2e-4:.6f} {0.5 * thick * MM:.6f} {half_h:.6f}" '
            f'pos="{c[0] * MM:.6f} {c[1] * MM:.6f} 0" euler="0 0 {ang:.6f}"/>')


def wall_geoms(ph: Phantom, p: PhysicsConfig) -> list[str]:
    """Boxes along both walls of every vessel (left out where they would close another vessel's
    lumen, i.e. at the junctions), end caps, and the plaques."""
    half_h = 0.5 * p.channel_depth_mm * MM + 1e-3
    out: list[str] = []
    t = p.wall_thickness_mm
    for vi, v in enumerate(ph.vessels):
        stride = max(1, int(round(p.wall_segment_mm)))
        idx = np.unique(np.r_[np.arange(0, len(v.points), stride), len(v.points) - 1])
        for side in (1.0, -1.0):
            inner = _offset(v.points, side * v.radius)[idx]
            centre = _offset(v.points, side * (v.radius + 0.5 * t))[idx]
            for k in range(len(idx) - 1):
                probes = (0.5 * (inner[k] + inner[k + 1]), centre[k], centre[k + 1], 0.5 * (centre[k] + centre[k + 1]))
                if any(_inside_other(ph, vi, q) for q in probes):
                    continue
                out.append(_box(centre[k], centre[k + 1], t, half_h))
        end, tan = v.points[-1], v.tangents[-1]         # close every vessel's far end
        nrm = np.array([-tan[1], tan[0]])
        r = float(v.radius[-1]) + t
        a, b = end + tan * 0.5 * t + nrm * r, end + tan * 0.5 * t - nrm * r
        if not any(_inside_other(ph, vi, q) for q in (end + tan * 0.5 * t, end + tan * 0.5 * t + 0.5 * nrm * r, end + tan * 0.5 * t - 0.5 * nrm * r)):
            out.append(_box(a, b, t, half_h))
    for pl in ph.plaques:                           # a block centred on the wall: half in the lumen, half in the wall
        out.append(f'<geom class="plaque" type="box" size="{0.5 * pl.length_mm * MM:.6f} {pl.height_mm * MM:.6f} {half_h:.6f}" '
                   f'pos="{pl.center[0] * MM:.6f} {pl.center[1] * MM:.6f} 0" euler="0 0 {np.deg2rad(pl.angle_deg):.6f}"/>')
    return out


def _inside_other(ph: Phantom, vi: int, xy: np.ndarray) -> bool:
    """Whether ``xy`` (mm) lies strictly inside the lumen of a vessel other than ``vi``."""
    for j, w in enumerate(ph.vessels):
        if j == vi:
            continue
        d = np.linalg.norm(w.points - xy, axis=1)
        k = int(np.argmin(d))
        if d[k] < float(w.radius[k]) * 0.98:
            return True
    return False


def sheath_geoms(p: PhysicsConfig, length_mm: float, inlet_radius_mm: float) -> list[str]:
    """Two straight walls on the -x axis from the carriage to the phantom's inlet (the sheath), and
    the inlet's end walls from the sheath out to the lumen's walls."""
    half_h = 0.5 * p.channel_depth_mm * MM + 1e-3
    x0, x1 = -length_mm - 5.0, 0.0
    out = []
    for s in (1.0, -1.0):
        y = s * (p.sheath_radius_mm + 0.5 * p.wall_thickness_mm)
        out.append(_box(np.array([x0, y]), np.array([x1, y]), p.wall_thickness_mm, half_h))
        x = -0.5 * p.wall_thickness_mm
        out.append(_box(np.array([x, s * p.sheath_radius_mm]), np.array([x, s * (inlet_radius_mm + p.wall_thickness_mm)]),
                        p.wall_thickness_mm, half_h))
    return out


def build_mjcf(ph: Phantom, p: PhysicsConfig) -> str:
    """The MJCF text of ``ph`` with the wire's tip at the phantom's start, straight along +x."""
    verts = wire_vertices(p)
    straight = (p.wire_length_mm - p.tip_length_mm)
    carriage_x = float(ph.start[0]) - straight           # tip segment begins at the start point
    vert = " ".join(f"{x:.6f}" for x in verts.ravel())
    half_d = 0.5 * p.channel_depth_mm * MM
    geoms = "\n    ".join(wall_geoms(ph, p) + sheath_geoms(p, -carriage_x + 10.0, float(ph.vessels[0].radius[0])))
    mu = p.wall_friction
    return f"""<mujoco model="{ph.id}">
  <compiler autolimits="true" angle="radian"/>
  <option timestep="{p.timestep_s:.15g}" gravity="0 0 0" integrator="implicitfast" solver="{p.solver}"
          iterations="{p.iterations}" ls_iterations="6" tolerance="1e-6"/>
  <extension><plugin plugin="mujoco.elasticity.cable"/></extension>
  <default>
    <geom solref="{p.contact_timeconst_s:g} 1" solimp="0.95 0.99 0.0002 0.5 2"/>
    <default class="wall"><geom contype="1" conaffinity="0" friction="{mu} 0.005 0.0001" rgba=".8 .3 .3 1"/></default>
    <default class="plaque"><geom contype="4" conaffinity="0" friction="{p.plaque_friction:g} 0.005 0.0001" rgba=".9 .9 .2 1"/></default>
  </default>
  <worldbody>
    {geoms}
    <geom class="wall" type="plane" size="1 1 0.01" pos="0 0 {-half_d:.6f}"/>
    <geom class="wall" type="plane" size="1 1 0.01" pos="0 0 {half_d:.6f}" zaxis="0 0 -1"/>
    <body name="carriage" pos="{carriage_x * MM:.6f} 0 0">
      <joint name="slide" type="slide" axis="1 0 0" damping="0"/>
      <joint name="twist" type="hinge" axis="1 0 0" damping="0"/>
      <inertial pos="0 0 0" mass="{p.carriage_mass_kg:g}" diaginertia="1e-6 1e-6 1e-6"/>
      <composite prefix="w" type="cable" vertex="{vert}" initial="none">
        <plugin plugin="mujoco.elasticity.cable">
          <config key="twist" value="{p.twist_modulus_pa:g}"/>
          <config key="bend" value="{p.bend_modulus_pa:g}"/>
          <config key="vmax" value="0"/>
        </plugin>
        <joint kind="main" damping="{p.joint_damping:g}" armature="{p.joint_armature:g}"/>
        <geom type="capsule" size="{p.wire_radius_mm * MM:.6f}" density="{p.density_kg_m3:g}" contype="2" conaffinity="5"
              friction="{mu} 0.005 0.0001" rgba=".2 .2 .9 1"/>
      </composite>
    </body>
  </worldbody>
  <actuator>
    <position name="push" joint="slide" kp="{p.push_kp_n_m:g}" kv="{p.push_kv_n_s_m:g}"/>
    <position name="rotate" joint="twist" kp="{p.rot_kp_nm_rad:g}" kv="{p.rot_kv_nms_rad:g}"/>
  </actuator>
</mujoco>
"""
