"""Procedural planar vessel phantoms (mm) like the paper's models (Fig. 6): three designed kinds and a
"medical" kind (a tortuous branching tree that narrows distally), several seeded instances per kind.

Every phantom enters at the origin heading +x (the introducer sheath lies on the -x axis, where the
robot pushes the wire in). A phantom is a tree of vessels; each vessel is a centre line (n, 2) mm with
a radius per point (n,) mm, and a child vessel starts on a point of its parent's centre line. The
route is the chain of vessels from the root to the vessel that holds the target; a vessel off the
route that branches from it is a wrong branch. Plaques are round obstacles on a wall (case III).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy.spatial import cKDTree

from core.errors import UnknownNameError

KINDS = ("designed_1", "designed_2", "designed_3", "medical")
STEP_MM = 1.0            # centre-line sampling


@dataclass(frozen=True)
class Vessel:
    """One vessel: ``points`` (n, 2) mm centre line from its origin, ``radius`` (n,) mm lumen radius,
    ``parent`` the index of the vessel it branches from (-1: the root), ``origin`` the index of the
    parent's centre-line point it starts at."""

    name: str
    points: np.ndarray
    radius: np.ndarray
    parent: int = -1
    origin: int = 0

    @cached_property
    def arc_mm(self) -> np.ndarray:
        """Arc length (n,) mm along the centre line."""
        return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(self.points, axis=0), axis=1))])

    @cached_property
    def tangents(self) -> np.ndarray:
        """Unit tangent (n, 2) of the centre line."""
        t = np.gradient(self.points, axis=0)
        return t / np.linalg.norm(t, axis=1, keepdims=True)


@dataclass(frozen=True)
class Plaque:
    """A plaque on one wall of ``vessel``: a block across the channel depth standing on the wall, its
    steep upstream face ``length_mm`` long along the vessel, reaching ``height_mm`` into the lumen
    (``gap_mm`` left at its crest). ``center`` (2,) mm is the block's centre (half of it inside the
    wall), ``angle_deg`` its axis along the vessel, ``side`` +1 on the left wall (seen downstream)."""

    vessel: int
    center: np.ndarray
    length_mm: float
    height_mm: float
    angle_deg: float
    side: int
    gap_mm: float

    def corners(self) -> np.ndarray:
        """The block's outline (4, 2) mm: its part in the lumen plus as much again inside the wall."""
        a = np.deg2rad(self.angle_deg)
        u, n = np.array([np.cos(a), np.sin(a)]), np.array([-np.sin(a), np.cos(a)])
        hl, hh = 0.5 * self.length_mm, self.height_mm
        return np.array([self.center + sx * hl * u + sy * hh * n for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))])


@dataclass(frozen=True)
class Phantom:
    """A vessel phantom: vessels (tree), plaques, the start (on the root, the tip's initial place), the
    target point and the route (vessel indices root -> target vessel)."""

    id: str
    kind: str
    index: int
    vessels: tuple[Vessel, ...]
    start: np.ndarray
    target: np.ndarray
    route: tuple[int, ...]
    plaques: tuple[Plaque, ...] = field(default_factory=tuple)

    @property
    def target_vessel(self) -> int:
        return self.route[-1]

    @cached_property
    def extent_mm(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of every lumen, with a margin; the start of the sheath is left out."""
        pts = np.concatenate([v.points for v in self.vessels])
        r = max(float(v.radius.max()) for v in self.vessels) + 4.0
        return float(pts[:, 0].min() - r), float(pts[:, 1].min() - r), float(pts[:, 0].max() + r), float(pts[:, 1].max() + r)

    @cached_property
    def _dense(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        pts = np.concatenate([v.points for v in self.vessels])
        rad = np.concatenate([v.radius for v in self.vessels])
        tan = np.concatenate([v.tangents for v in self.vessels])
        vid = np.concatenate([np.full(len(v.points), i) for i, v in enumerate(self.vessels)])
        return pts, rad, tan, vid

    @cached_property
    def _tree(self) -> cKDTree:
        return cKDTree(self._dense[0])

    def locate(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For points (m, 2) mm: the vessel each lies in (-1 outside every lumen), its lumen radius and
        local centre-line tangent there (of the centre-line point nearest in radii among the 8 nearest)."""
        xy = np.atleast_2d(np.asarray(xy, float))
        pts, rad, tan, vid = self._dense
        dist, idx = self._tree.query(xy, k=min(8, len(pts)))
        rel = dist / rad[idx]
        j = np.argmin(rel, axis=1)
        r = np.arange(len(xy))
        k = idx[r, j]
        inside = rel[r, j] <= 1.05
        return np.where(inside, vid[k], -1), rad[k], tan[k]

    def axis_alignment(self, xy: np.ndarray, direction: np.ndarray, k: int = 16) -> np.ndarray:
        """For points (m, 2) mm and directions (m, 2): the best |cos| between the direction and the
        centre-line tangent of every lumen the point lies in (each vessel's centre-line point nearest
        the point, among the ``k`` nearest of all); 1 outside every lumen. At a junction a direction
        along either vessel is aligned (0..1, shape (m,))."""
        xy = np.atleast_2d(np.asarray(xy, float))
        d = np.atleast_2d(np.asarray(direction, float))
        d = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
        pts, rad, tan, vid = self._dense
        dist, idx = self._tree.query(xy, k=min(k, len(pts)))
        dist, idx = np.atleast_2d(dist), np.atleast_2d(idx)
        v = vid[idx]                                                     # (m, k)
        earlier = np.tril(np.ones((v.shape[1], v.shape[1]), bool), -1)  # [j, i]: column i before column j
        first = ~np.any((v[:, :, None] == v[:, None, :]) & earlier[None], axis=2)
        inside = first & (dist / rad[idx] <= 1.05)
        cos = np.abs(np.einsum("mkc,mc->mk", tan[idx], d))
        return np.where(inside.any(axis=1), np.where(inside, cos, 0.0).max(axis=1), 1.0)

    def vessel_of(self, xy: np.ndarray) -> int:
        """The vessel the point (2,) mm lies in; -1 outside every lumen."""
        return int(self.locate(np.asarray(xy, float)[None])[0][0])

    def junction(self, vessel: int) -> np.ndarray:
        """The point (2,) mm where ``vessel`` leaves its parent."""
        v = self.vessels[vessel]
        return self.vessels[v.parent].points[v.origin] if v.parent >= 0 else v.points[0]

    @cached_property
    def route_centreline(self) -> np.ndarray:
        """The centre line (n, 2) mm from the start to the target along the route."""
        return path_centreline(self, self.route, self.start, self.target)

    @cached_property
    def route_length_mm(self) -> float:
        return float(np.linalg.norm(np.diff(self.route_centreline, axis=0), axis=1).sum())

    def wrong_branches(self) -> tuple[int, ...]:
        """Vessels that leave the route (their parent is on it) and are not on it: the wrong turns."""
        on = set(self.route)
        return tuple(i for i, v in enumerate(self.vessels) if i not in on and v.parent in on)

    def wrong_turns(self) -> tuple[int, ...]:
        """The wrong branches and the route vessels that run on (>= 15 mm) past the route's turn off them."""
        runs_on = tuple(vi for k, vi in enumerate(self.route[:-1])
                        if self.vessels[vi].arc_mm[-1] - self.vessels[vi].arc_mm[self.vessels[self.route[k + 1]].origin] >= 15.0)
        return self.wrong_branches() + runs_on


# ----------------------------------------------------------------------------------------------- geometry

def path_centreline(ph: Phantom, route: tuple[int, ...], start: np.ndarray, end: np.ndarray | None = None) -> np.ndarray:
    """The centre line (n, 2) mm along ``route`` from the point nearest ``start`` on its first vessel
    to the point nearest ``end`` on its last (its far end when ``end`` is None)."""
    parts = []
    for j, vi in enumerate(route):
        v = ph.vessels[vi]
        lo, hi = 0, len(v.points)
        if j + 1 < len(route):
            hi = ph.vessels[route[j + 1]].origin + 1
        elif end is not None:
            hi = int(np.argmin(np.linalg.norm(v.points - np.asarray(end), axis=1))) + 1
        if j == 0:
            lo = int(np.argmin(np.linalg.norm(v.points[:hi] - np.asarray(start), axis=1)))
        parts.append(v.points[lo:hi])
    return np.concatenate(parts)


def arc_path(start: np.ndarray, heading_deg: float, pieces: list[tuple[float, float]], step: float = STEP_MM) -> np.ndarray:
    """A smooth polyline (n, 2) mm from ``start``: each piece (length mm, total turn deg) turns evenly."""
    p = np.asarray(start, float).copy()
    h = np.deg2rad(heading_deg)
    out = [p.copy()]
    for length, turn in pieces:
        n = max(1, int(round(length / step)))
        dh = np.deg2rad(turn) / n
        for _ in range(n):
            h += dh
            p = p + (length / n) * np.array([np.cos(h), np.sin(h)])
            out.append(p.copy())
    return np.asarray(out)


def _radius(n: int, r0: float, r1: float) -> np.ndarray:
    return np.linspace(r0, r1, n)


def _heading_deg(points: np.ndarray, i: int) -> float:
    d = points[min(i + 2, len(points) - 1)] - points[max(i - 2, 0)]
    return float(np.rad2deg(np.arctan2(d[1], d[0])))


def _child(parent: Vessel, pi: int, name: str, pid: int, turn_deg: float, pieces: list[tuple[float, float]], r0: float, r1: float) -> Vessel:
    """A vessel leaving ``parent`` at point ``pi`` at ``turn_deg`` to the parent's heading."""
    pts = arc_path(parent.points[pi], _heading_deg(parent.points, pi) + turn_deg, pieces)
    return Vessel(name, pts, _radius(len(pts), r0, r1), parent=pid, origin=pi)


def _point_at(v: Vessel, s_mm: float) -> int:
    return int(np.clip(np.searchsorted(v.arc_mm, s_mm), 1, len(v.points) - 2))


def _tortuous(rng: np.random.Generator, n: int, length: float, amp_deg: float) -> list[tuple[float, float]]:
    """``n`` pieces over ``length`` mm with alternating random turns (a tortuous vessel)."""
    sign = rng.choice([-1.0, 1.0])
    pieces = []
    for _ in range(n):
        pieces.append((length / n, sign * rng.uniform(0.4, 1.0) * amp_deg))
        sign = -sign
    return pieces


# ----------------------------------------------------------------------------------------------- kinds

def _designed_1(rng: np.random.Generator) -> tuple[list[Vessel], int]:
    """A Y bifurcation after a straight inlet."""
    r = rng.uniform(2.6, 3.0)
    root = Vessel("trunk", (p := arc_path((0, 0), 0.0, [(rng.uniform(32, 38), 0.0)])), _radius(len(p), r, r))
    a, b = rng.uniform(32, 50), rng.uniform(32, 50)
    end = len(root.points) - 1
    left = _child(root, end, "left", 0, a, [(rng.uniform(30, 38), rng.uniform(-20, 5))], r * 0.9, r * 0.8)
    right = _child(root, end, "right", 0, -b, [(rng.uniform(30, 38), rng.uniform(-5, 20))], r * 0.9, r * 0.8)
    return [root, left, right], int(rng.integers(1, 3))


def _designed_2(rng: np.random.Generator) -> tuple[list[Vessel], int]:
    """A curved trunk with a side branch off its outer bend; target: the side branch or the trunk's end."""
    r = rng.uniform(2.6, 3.0)
    turn = rng.choice([-1.0, 1.0]) * rng.uniform(25, 40)
    pts = arc_path((0, 0), 0.0, [(22.0, 0.0), (rng.uniform(18, 24), turn), (rng.uniform(28, 36), -0.3 * turn)])
    root = Vessel("trunk", pts, _radius(len(pts), r, r * 0.8))
    pi = _point_at(root, rng.uniform(40, 46))
    side = _child(root, pi, "side", 0, -np.sign(turn) * rng.uniform(45, 65), [(rng.uniform(26, 32), np.sign(turn) * rng.uniform(5, 20))],
                  r * 0.85, r * 0.75)
    return [root, side], int(rng.integers(0, 2))


def _designed_3(rng: np.random.Generator) -> tuple[list[Vessel], int]:
    """Two successive bifurcations; the target lies in a second-level branch."""
    r = rng.uniform(2.7, 3.1)
    root = Vessel("trunk", (p := arc_path((0, 0), 0.0, [(rng.uniform(24, 28), 0.0)])), _radius(len(p), r, r))
    end = len(root.points) - 1
    s1 = rng.choice([-1.0, 1.0])
    a = _child(root, end, "upper" if s1 > 0 else "lower", 0, s1 * rng.uniform(30, 42), [(rng.uniform(22, 26), -s1 * rng.uniform(20, 35))],
               r * 0.95, r * 0.9)
    b = _child(root, end, "lower" if s1 > 0 else "upper", 0, -s1 * rng.uniform(30, 45), [(rng.uniform(24, 30), 0.0)], r * 0.85, r * 0.8)
    ea = len(a.points) - 1
    a1 = _child(a, ea, "a1", 1, rng.uniform(30, 45), [(rng.uniform(22, 28), 0.0)], r * 0.85, r * 0.75)
    a2 = _child(a, ea, "a2", 1, -rng.uniform(30, 45), [(rng.uniform(22, 28), 0.0)], r * 0.85, r * 0.75)
    return [root, a, b, a1, a2], int(rng.integers(3, 5))


def _medical(rng: np.random.Generator) -> tuple[list[Vessel], int]:
    """A tortuous trunk narrowing distally with two or three tortuous branches off one side (like the
    supra-aortic branches off the arch); at each branch point the trunk swerves away from the branch
    (an asymmetric bifurcation, as arteries divide), so the wire rides the wall of the branches' side."""
    r = rng.uniform(2.5, 2.8)
    side = float(rng.choice([-1.0, 1.0]))
    pieces: list[tuple[float, float]] = [(18.0, 0.0)]
    at: list[tuple[float, float]] = []
    length = 18.0
    for k in range(int(rng.integers(2, 4))):
        seg = rng.uniform(6, 10) if k == 0 else rng.uniform(12, 16)
        pieces.append((seg, rng.uniform(-12, 12)))
        length += seg
        at.append((length, side))
        pieces.append((5.0, -side * rng.uniform(12, 22)))
        length += 5.0
    pieces.append((rng.uniform(12, 18), rng.uniform(-12, 12)))
    pts = arc_path((0, 0), 0.0, pieces)
    root = Vessel("trunk", pts, _radius(len(pts), r, r * 0.75))
    vessels = [root]
    for k, (s_mm, sd) in enumerate(at):
        pi = _point_at(root, s_mm)
        rr = float(root.radius[pi]) * rng.uniform(0.8, 0.92)
        vessels.append(_child(root, pi, f"branch{k + 1}", 0, sd * rng.uniform(28, 40),
                              [(6.0, 0.0)] + _tortuous(rng, 2, rng.uniform(16, 22), 25.0), rr, rr * 0.8))
    return vessels, int(rng.integers(max(1, len(vessels) - 2), len(vessels)))      # one of the two distal branches


_KIND_BUILDERS = {"designed_1": _designed_1, "designed_2": _designed_2, "designed_3": _designed_3, "medical": _medical}


def _route(vessels: list[Vessel], target_vessel: int) -> tuple[int, ...]:
    chain = [target_vessel]
    while vessels[chain[-1]].parent >= 0:
        chain.append(vessels[chain[-1]].parent)
    return tuple(reversed(chain))


def _valid(vessels: list[Vessel]) -> bool:
    """No vessel runs into another one away from its own junction (lumen overlap only where they meet)."""
    for i, v in enumerate(vessels):
        for j, w in enumerate(vessels):
            if j <= i:
                continue
            d = np.linalg.norm(v.points[:, None, :] - w.points[None, :, :], axis=2)
            close = d < (v.radius[:, None] + w.radius[None, :] + 2.0)
            if not close.any():
                continue
            junction = vessels[j].points[0] if w.parent == i or w.parent == v.parent else v.points[0]
            far = np.linalg.norm(v.points - junction, axis=1)[:, None] > 14.0
            far = far & (np.linalg.norm(w.points - junction, axis=1)[None, :] > 14.0)
            if (close & far).any():
                return False
    return True


def _plaque(vessels: list[Vessel], route: tuple[int, ...], rng: np.random.Generator) -> Plaque:
    """A plaque on the route's trunk between the start and the first junction off the route."""
    trunk = vessels[route[0]]
    first = min((v.origin for v in vessels if v.parent == route[0]), default=len(trunk.points) - 1)
    s_hi = trunk.arc_mm[first] - 8.0
    s = rng.uniform(max(16.0, s_hi - 12.0), max(17.0, s_hi))
    pi = _point_at(trunk, s)
    t = trunk.tangents[pi]
    normal = np.array([-t[1], t[0]])
    side = int(rng.choice([-1, 1]))
    r = float(trunk.radius[pi])
    height = r * rng.uniform(0.55, 0.75)              # the crest reaches a third of the way across the lumen
    wall = trunk.points[pi] + side * normal * r
    angle = float(np.rad2deg(np.arctan2(t[1], t[0])))
    return Plaque(route[0], wall, rng.uniform(1.6, 2.4), height, angle, side, gap_mm=2 * r - height)


def make_phantom(kind: str, index: int, seed: int = 0, plaque: bool = False) -> Phantom:
    """Instance ``index`` of ``kind`` (seeded by ``seed``): vessels, start, target, route and, with
    ``plaque``, one plaque on the trunk before the first junction (case III)."""
    if kind not in _KIND_BUILDERS:
        raise UnknownNameError(f"unknown phantom kind '{kind}'; valid: {', '.join(KINDS)}")
    rng = np.random.default_rng([int(seed), KINDS.index(kind), int(index)])
    for _ in range(50):
        vessels, tv = _KIND_BUILDERS[kind](rng)
        if _valid(vessels):
            break
    else:                                              # pragma: no cover - the builders are tuned to pass
        raise RuntimeError(f"could not draw a valid phantom {kind} #{index} (seed {seed})")
    route = _route(vessels, tv)
    tgt_v = vessels[tv]
    target = tgt_v.points[_point_at(tgt_v, tgt_v.arc_mm[-1] - 6.0)]
    start = vessels[0].points[_point_at(vessels[0], 6.0)]
    plaques = (_plaque(vessels, route, rng),) if plaque else ()
    pid = f"{kind}-{int(index)}" + ("p" if plaque else "")
    return Phantom(pid, kind, int(index), tuple(vessels), np.asarray(start, float), np.asarray(target, float), route, plaques)


def route_to(phantom: Phantom, vessel: int) -> tuple[int, ...]:
    """The chain of vessels from the root to ``vessel``."""
    return _route(list(phantom.vessels), int(vessel))


def off_route(phantom: Phantom, xy: np.ndarray, margin_mm: float = 3.0, route: tuple[int, ...] | None = None) -> bool:
    """Whether the point (2,) mm has left the route: inside a vessel off the route farther than
    ``margin_mm`` (+ the parent's radius) from its junction, or in a route vessel past the point where
    the route turns off it by that much. ``route`` defaults to the phantom's."""
    xy = np.asarray(xy, float)
    route = phantom.route if route is None else tuple(route)
    vessel, _, _ = phantom.locate(xy[None])
    vi = int(vessel[0])
    if vi < 0:
        return False
    if vi not in route:
        j = phantom.junction(vi)
        parent = phantom.vessels[phantom.vessels[vi].parent]
        return bool(np.linalg.norm(xy - j) > ostium_mm(phantom, vi, float(parent.radius[phantom.vessels[vi].origin])) + margin_mm)
    k = route.index(vi)
    if k + 1 >= len(route):
        return False
    v = phantom.vessels[vi]
    nxt = phantom.vessels[route[k + 1]]
    i = int(np.argmin(np.linalg.norm(v.points - xy, axis=1)))
    return bool(v.arc_mm[i] > v.arc_mm[nxt.origin] + ostium_mm(phantom, route[k + 1], float(nxt.radius[0])) + margin_mm)


def ostium_mm(phantom: Phantom, vessel: int, radius_mm: float) -> float:
    """How far (mm) from its junction a lumen of ``radius_mm`` crossing ``vessel``'s junction reaches
    along the other vessel: radius / sin(branch angle) (the ostium of a shallow branch is long)."""
    v = phantom.vessels[vessel]
    if v.parent < 0:
        return radius_mm
    t = phantom.vessels[v.parent].tangents[v.origin]
    d = v.tangents[min(3, len(v.points) - 1)]
    sin = abs(float(t[0] * d[1] - t[1] * d[0]))
    return radius_mm / max(sin, 0.35)
