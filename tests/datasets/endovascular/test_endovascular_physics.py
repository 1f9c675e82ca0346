"""The endovascular family's actions, phantoms and MuJoCo guidewire physics (datasets/endovascular)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from datasets.endovascular.actions import ACTIONS, N_ACTIONS, PULL, PUSH, ROTATE, RobotSpeeds, action_duration_s
from datasets.endovascular.mjcf import MM, PhysicsConfig, build_mjcf
from datasets.endovascular.phantom import KINDS, make_phantom, off_route
from datasets.endovascular.physics import GuidewireSim, StartState
from datasets.endovascular.planner import ExpertPlanner
from datasets.endovascular.scenario import make_scenario


def test_actions_are_the_papers_five_with_robot_durations():
    assert N_ACTIONS == 5
    assert [a.name for a in ACTIONS] == ["push", "push_rotate", "rotate", "pull_rotate", "pull"]
    assert [a.advance_mm for a in ACTIONS] == [0.6, 0.6, 0.0, -0.6, -0.6]
    assert [a.rotate_deg for a in ACTIONS] == [0.0, 6.0, 6.0, 6.0, 0.0]
    speeds = {"push_mm_s": 2.4, "rotate_deg_s": 40.0}
    # by hand: 0.6 / 2.4 = 0.25 s, 6 / 40 = 0.15 s, the synchronous combined action takes the slower axis
    assert [action_duration_s(i, speeds) for i in range(5)] == pytest.approx([0.25, 0.25, 0.15, 0.25, 0.25])
    assert action_duration_s(ROTATE, RobotSpeeds(push_mm_s=1.0, rotate_deg_s=2.0)) == pytest.approx(3.0)
    with pytest.raises(KeyError, match="unknown keys"):
        RobotSpeeds.from_config({"push_mm_s": 1.0, "speed": 2.0})
    with pytest.raises(IndexError):
        action_duration_s(5)


@pytest.mark.parametrize("kind", KINDS)
def test_phantoms_are_seeded_and_their_start_and_target_lie_in_the_lumen(kind):
    a, b = make_phantom(kind, 0, 0), make_phantom(kind, 0, 0)
    c = make_phantom(kind, 1, 0)
    assert np.array_equal(a.vessels[0].points, b.vessels[0].points)
    assert len(a.vessels) != len(c.vessels) or not all(np.array_equal(u.points, v.points) for u, v in zip(a.vessels, c.vessels, strict=True))
    assert a.vessel_of(a.start) == 0 and a.vessel_of(a.target) == a.target_vessel
    cl = a.route_centreline
    assert np.linalg.norm(cl[0] - a.start) < 1.0 and np.linalg.norm(cl[-1] - a.target) < 1.0
    assert 40.0 < a.route_length_mm < 95.0          # the wire (100 mm, ~95 mm beyond the sheath) reaches every target
    assert not off_route(a, a.target) and not off_route(a, a.start)
    for w in a.wrong_branches():                      # the far end of a wrong branch is off the route
        assert off_route(a, a.vessels[w].points[-3])


def test_mjcf_builds_a_cable_plugin_guidewire():
    ph = make_phantom("designed_1", 0)
    p = PhysicsConfig()
    m = mujoco.MjModel.from_xml_string(build_mjcf(ph, p))
    assert m.nplugin >= 1                             # the mujoco.elasticity.cable instance
    assert m.opt.timestep == pytest.approx(1 / 270)
    n_caps = sum(1 for g in range(m.ngeom) if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE)
    assert n_caps == p.shaft_bodies + p.tip_bodies
    with pytest.raises(KeyError, match="unknown keys"):
        PhysicsConfig.from_config({"shaft_bodies": 4, "bogus": 1})
    with pytest.raises(KeyError, match="resolution"):
        PhysicsConfig.from_config({"resolution": "nope", "resolutions": {"default": {}}})
    assert PhysicsConfig.from_config({"resolution": "fine", "resolutions": {"fine": {"shaft_bodies": 24}}}).shaft_bodies == 24


@pytest.fixture(scope="module")
def sim():
    return GuidewireSim(make_phantom("designed_1", 0), None, seed=3)


def test_push_advances_the_tip_and_samples_force_at_90_hz(sim):
    sim.reset()
    tip0 = sim.tip_xy().copy()
    outs = [sim.apply(PUSH) for _ in range(20)]
    adv = sim.tip_xy()[0] - tip0[0]
    assert 0.8 * 12.0 < adv < 12.3                    # 20 x 0.6 mm commanded in a straight free trunk
    assert sim.time_s == pytest.approx(20 * 0.25, abs=20 * sim.model.opt.timestep)   # each action: whole physics steps
    k = len(sim.force_history())
    assert k == pytest.approx(sim.time_s * 90, abs=1)
    assert all(o.force_n.shape == o.events.shape for o in outs)
    assert not sim.event_history().any()              # free pushing: no physics event
    assert np.abs(sim.force_history()).max() < 0.1


def test_rotating_half_a_turn_flips_the_j_tip(sim):
    sim.reset(StartState(rotation_deg=0.0))
    assert sim.tip_bend() > 25.0                      # bent left
    for _ in range(30):                               # 30 x 6 deg
        sim.apply(ROTATE)
    assert sim.tip_bend() < -25.0 and sim.rotation_deg == pytest.approx(180.0)


@pytest.mark.slow
def test_pushing_into_a_closed_end_is_a_physics_event_with_a_rising_force(sim):
    sim.reset(StartState(rotation_deg=0.0))          # J bent left: it enters the left branch, closed at its end
    for _ in range(150):
        sim.apply(PUSH)
    ev = sim.event_history()
    f = sim.force_history()
    assert ev.any(), "the tip pushed against the end cap must be blocked / buckled"
    assert f[ev].mean() > f[~ev].mean() + 0.05        # abnormal samples carry the resistance
    assert sim.in_wrong_branch() == (sim.phantom.target_vessel != 1)
    tip = sim.tip_xy().copy()
    pulls = [sim.apply(PULL) for _ in range(80)]
    assert not pulls[-1].events.any()                 # pulling back far enough relieves the buckled wire
    assert np.linalg.norm(sim.tip_xy() - tip) > 20.0  # 80 x 0.6 mm = 48 mm pulled: the tip comes back out of the branch


def test_reached_target_uses_the_radius(sim):
    sim.reset()
    d = float(np.linalg.norm(sim.tip_xy() - sim.phantom.target))
    assert not sim.reached_target()
    assert sim.reached_target(radius_mm=d + 0.1)


@pytest.mark.slow
def test_force_mode_events_come_from_the_physics_not_from_the_measured_force():
    """The same motion with a quiet and a very noisy force sensor gives the same event labels."""
    ph = make_phantom("designed_1", 0)
    runs = []
    for noise in (0.0, 0.5):
        s = GuidewireSim(ph, {"force_noise_n": noise}, seed=1)
        s.reset(StartState(rotation_deg=0.0))
        for _ in range(140):
            s.apply(PUSH)
        runs.append((s.event_history(), s.force_history()))
    (ev0, f0), (ev1, f1) = runs
    assert ev0.any() and np.array_equal(ev0, ev1)
    assert np.abs(f1 - f0).mean() > 0.2                # the noisy sensor reads very different forces


def _push_until_blocked(s: GuidewireSim, extra: int, limit: int = 200) -> int:
    """Push until an action carries a physics event, then ``extra`` pushes more; the pushes made."""
    n = 0
    while n < limit:
        n += 1
        if s.apply(PUSH).events.any():
            break
    for _ in range(extra):
        s.apply(PUSH)
    return n + extra


def test_a_pull_after_a_long_blocked_push_retracts_the_carriage_at_once(sim):
    """No windup of the push command while the carriage stalls: after 150 pushes (90 mm commanded,
    the tip stalled at the end cap from about 60 mm), 4 pulls of 0.6 mm move the carriage back by
    about the 2.4 mm commanded (before the fix the wound-up command kept it going forward 0.2 mm)."""
    sim.reset(StartState(rotation_deg=0.0))
    for _ in range(150):
        sim.apply(PUSH)
    f_blocked = sim.force_history()[-30:].mean()
    car0 = float(sim.data.qpos[sim._slide]) / MM
    assert sim.inserted_mm == pytest.approx(90.0)      # the robot's commanded advance
    assert car0 < 80.0                                 # the carriage stalled well short of it
    assert 0.24 < f_blocked < 0.8                      # a blocked push at a manual operating force (paper: 0.24-0.79 N)
    for _ in range(4):
        sim.apply(PULL)
    assert float(sim.data.qpos[sim._slide]) / MM - car0 == pytest.approx(-2.4, abs=0.15)
    assert sim.force_history()[-9:].mean() < 0.5 * f_blocked     # the pull unloads the wire


@pytest.mark.slow
def test_pull_back_after_a_blocked_push_retracts_the_tip():
    """The expert's reaction (a few pushes after the first blocked one, then 4 pulls of 0.6 mm) moves
    the tip back by at least a fifth of the 2.4 mm pulled (the rest is the slack the compressed wire
    took up in the lumen) in every designed_1 end cap, bent either way."""
    for idx in (0, 1):
        s = GuidewireSim(make_phantom("designed_1", idx), None, seed=3)
        for rot in (0.0, 180.0):
            s.reset(StartState(rotation_deg=rot))
            _push_until_blocked(s, extra=3)
            car, tip = float(s.data.qpos[s._slide]), s.tip_xy().copy()
            for _ in range(4):
                s.apply(PULL)
            assert (float(s.data.qpos[s._slide]) - car) / MM < -2.2, (idx, rot)
            assert np.linalg.norm(s.tip_xy() - tip) > 0.5, (idx, rot)


def _expert(ph, case: str, style: str, seed: int, jitter_deg: float = 15.0, push_only: bool = False,
            n_max: int = 400) -> GuidewireSim:
    rng = np.random.default_rng(seed)
    s = GuidewireSim(ph, None, int(rng.integers(2**31)))
    s.reset(make_scenario(ph, case, rng, jitter_deg=jitter_deg).start)
    planner = ExpertPlanner(style, np.random.default_rng([seed, 1]))
    for _ in range(n_max):
        if s.reached_target():
            break
        s.apply(PUSH if push_only else planner.act(s))
    return s


def test_an_expert_run_through_designed_2_junctions_is_not_labelled_abnormal():
    """No obstacle, an expert steering (case II(a)): the shaft crossing a junction lies along the
    trunk while its midpoint is also inside the branch - not a buckle (before the fix designed_2-1
    had 92 'buckled' samples at 0.014 N)."""
    for idx in (0, 1, 2):
        s = _expert(make_phantom("designed_2", idx), "II(a)", "steady", idx)
        ev = s.event_history()
        assert s.reached_target(), idx
        assert ev.mean() < 0.01, (idx, int(ev.sum()))


def test_buckled_needs_a_fold_or_a_stall_and_a_backward_tip_does_not_advance(sim):
    """A shaft capsule across a junction, aligned with one of the two vessels, is not off-axis; a wire
    pushed into the end cap is labelled buckled / blocked."""
    ph = sim.phantom
    j = ph.vessels[0].points[-1]
    branch = ph.vessels[1].tangents[2]
    across = np.array([-branch[1], branch[0]])
    assert ph.axis_alignment([j, j], [branch, [1.0, 0.0]]) == pytest.approx([1.0, 1.0], abs=1e-3)
    assert ph.axis_alignment(ph.vessels[1].points[10:11], [across])[0] < 0.5
    sim.reset(StartState(rotation_deg=0.0))
    _push_until_blocked(sim, extra=40)
    out = sim.apply(PUSH)
    assert out.events.all() and (out.kinds["blocked"] | out.kinds["buckled"]).all()


def _past_plaque_mm(ph, tip: np.ndarray) -> float:
    """How far (mm, along the route's centre line) the tip is past the plaque."""
    cl = ph.route_centreline
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(cl, axis=0), axis=1))]
    return float(arc[np.argmin(np.linalg.norm(cl - tip, axis=1))] - arc[np.argmin(np.linalg.norm(cl - ph.plaques[0].center, axis=1))])


@pytest.mark.parametrize("idx", [0, 1, 2])
def test_the_plaque_stops_a_misoriented_j_tip_pushed_alone(idx):
    """Case III: pushing alone passes the plaque with the J bent away from its wall (III(a)) but not
    with the J bent towards it (III(b): the tip presses its upstream face at a manual force, at most
    about 0.5 N from the drive, and stays there) within 60 pushes."""
    ph = make_phantom("medical", idx, plaque=True)
    a = _expert(ph, "III(a)", "steady", 0, jitter_deg=0.0, push_only=True, n_max=60)
    b = _expert(ph, "III(b)", "steady", 0, jitter_deg=0.0, push_only=True, n_max=60)
    assert _past_plaque_mm(ph, a.tip_xy()) > 8.0
    assert _past_plaque_mm(ph, b.tip_xy()) < 1.0
    assert b.force_history().max() < 0.8                      # held at a manual force, not forced through


@pytest.mark.slow
def test_the_expert_passes_the_plaque_by_pulling_back_and_rotating():
    """III(b): the expert (pull back, rotate, push) reaches the target on at least 2 of 3 medical phantoms."""
    ok = [_expert(make_phantom("medical", i, plaque=True), "III(b)", "steady", i).reached_target() for i in range(3)]
    assert sum(ok) >= 2, ok


COARSE = {"shaft_bodies": 8, "tip_bodies": 3, "steps_per_sample": 2}     # the chain's resolution (2 steps per sample)


@pytest.mark.parametrize("kind,case,physics", [
    ("medical", "III(b)", COARSE),                                        # the plaque: plaque and blocked events
    ("designed_3", "II(c)", {}),                                          # a wrong-branch start; 3 steps per sample
    ("designed_2", None, {**COARSE, "buckle_tilt_deg": 8.0, "buckle_fold_deg": 4.0}),   # pushes, low limits: buckled
])
@pytest.mark.slow
def test_per_action_events_equal_the_sample_by_sample_reference(kind, case, physics):
    """The action loop that records each sample's state and computes the action's events at once gives
    the reference's force samples, events of every kind, tips, times and final state, bit for bit, on
    expert actions mixed with random ones (a case), or mostly pushes from a turned start (no case)."""
    from tests.reference_guidewire import SampleBySampleSim

    cfg = PhysicsConfig.from_config(physics)
    ph = make_phantom(kind, 1, 0, plaque=case is not None and case.startswith("III"))
    runs = []
    for cls in (SampleBySampleSim, GuidewireSim):
        s = cls(ph, cfg, 3)
        rng = np.random.default_rng(2)
        if case is None:
            s.reset(StartState(rotation_deg=90.0))
            outs = [s.apply(PUSH if rng.random() < 0.7 else int(rng.integers(0, N_ACTIONS))) for _ in range(150)]
        else:
            s.reset(make_scenario(ph, case, np.random.default_rng(1)).start)
            planner = ExpertPlanner("steady", np.random.default_rng(1))
            outs = [s.apply(planner.act(s) if i % 3 else int(rng.integers(0, N_ACTIONS))) for i in range(150)]
        runs.append((outs, s))
    (ref, rs), (new, ns) = runs
    for a, b in zip(ref, new, strict=True):
        assert a.action == b.action and a.duration_s == b.duration_s
        for x, y in ((a.force_n, b.force_n), (a.events, b.events), (a.time_s, b.time_s)):
            assert x.dtype == y.dtype and np.array_equal(x, y)
        assert all(np.array_equal(a.kinds[k], b.kinds[k]) for k in a.kinds)
    assert np.array_equal(rs.tip_track(), ns.tip_track()) and np.array_equal(rs.data.qpos, ns.data.qpos)
    assert rs.time_s == ns.time_s and rs.inserted_mm == ns.inserted_mm and rs.rotation_deg == ns.rotation_deg
    fired = {k: int(sum(o.kinds[k].sum() for o in ref)) for k in ref[0].kinds}
    expected = {"medical": "plaque", "designed_3": "blocked", "designed_2": "buckled"}[kind]
    assert fired[expected] > 0, fired
