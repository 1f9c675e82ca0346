"""How the simulated users' misoperations arise (``datasets.scleral.simulator.Behaviour``): the lapse
hazard's fatigue and speed factors, the slow pivot creep towards peripheral targets, the presets and
their config, and the unsafe-event rate against the paper's."""

import math

import numpy as np
import pytest

from datasets.scleral.simulator import BEHAVIOURS, USERS, Behaviour, VesselFollowingTrial, behaviour_from_config
from pipelines.families.scleral.simulator_stats import PAPER_EVENTS_PER_TRIAL, unsafe_stats


def test_hazard_factor_is_fatigue_times_speed_by_hand():
    b = Behaviour(fatigue_per_min=1.5, speed_exponent=2.0, hazard_scale=0.5)
    assert b.hazard_factor(0.0, 1.0) == pytest.approx(0.5)
    assert b.hazard_factor(60.0, 1.0) == pytest.approx(0.5 * 2.5)
    assert b.hazard_factor(30.0, 2.0) == pytest.approx(0.5 * 1.75 * 4.0)
    assert b.hazard_factor(30.0, -0.25) == 0.0   # backing off: no lapse starts
    assert Behaviour().hazard_factor(300.0, 3.0) == 1.0   # memoryless: the constant hazard


def test_creep_pushes_outwards_beyond_the_free_rotation_and_leaks():
    b = Behaviour(creep_mm_s_per_deg=0.1, creep_free_deg=4.0, creep_tau_s=2.0)
    trial = VesselFollowingTrial(USERS["U1"], seed=3, behaviour=b)
    trial.thx, trial.thy = 0.0, 6.0
    vx, vy = trial._creep_velocity(False)
    assert (vx, vy) == pytest.approx((0.0, 0.1 * 2.0))
    trial.thx, trial.thy = 3.0, 0.0   # inside the free rotation: only the leak
    trial.cx, trial.cy = 0.4, 0.0
    assert trial._creep_velocity(False) == pytest.approx((-0.4 / 2.0, 0.0))
    assert trial._creep_velocity(True) == pytest.approx((-0.4 / 0.2, 0.0))   # re-centred when cautious
    # integrated at a held rotation, the creep settles at push x tau (Euler steps of 5 ms)
    trial.cx = trial.cy = 0.0
    trial.thx, trial.thy = 5.0 / math.sqrt(2), 5.0 / math.sqrt(2)
    for _ in range(4000):
        dx, dy = trial._creep_velocity(False)
        trial.cx += dx * 0.005
        trial.cy += dy * 0.005
    assert math.hypot(trial.cx, trial.cy) == pytest.approx(0.1 * 1.0 * 2.0, rel=1e-3)
    assert trial.cx == pytest.approx(trial.cy)


def test_memoryless_never_creeps_and_the_paper_preset_does():
    rec0 = VesselFollowingTrial(USERS["U3"], seed=5, behaviour=BEHAVIOURS["memoryless"])
    rec1 = VesselFollowingTrial(USERS["U3"], seed=5, behaviour=BEHAVIOURS["paper"])
    for t in (rec0, rec1):
        while not t.done:
            t.step(False)
    s0, s1 = rec0.record()["sim_state"], rec1.record()["sim_state"]
    assert np.all(s0[:, 5:] == 0)
    assert np.abs(s1[:, 5:]).max() > 0.05   # mm
    # the plan (vessel, view) comes from the seed alone, whatever the behaviour
    assert rec0.plan == rec1.plan


def test_behaviour_config_presets_overrides_and_refusals():
    assert behaviour_from_config(None) == BEHAVIOURS["paper"]
    assert behaviour_from_config({"preset": "memoryless"}) == Behaviour()
    b = behaviour_from_config({"preset": "paper", "fatigue_per_min": 0})
    assert b.fatigue_per_min == 0.0 and b.creep_mm_s_per_deg == BEHAVIOURS["paper"].creep_mm_s_per_deg
    with pytest.raises(ValueError, match=r"preset: unknown 'tired'.*memoryless"):
        behaviour_from_config({"preset": "tired"})
    with pytest.raises(ValueError, match=r"unknown fields \['fatigue'\]"):
        behaviour_from_config({"preset": "paper", "fatigue": 1})


@pytest.mark.slow
def test_the_paper_preset_unsafe_event_rate_matches_the_papers():
    """The paper: 132 unsafe events in 100 trials with C0-C3 pooled (warnings avert some), so an
    open-loop (C0) trial has at least about as many; tolerance: 1x to 2.5x the pooled rate."""
    s = unsafe_stats(BEHAVIOURS["paper"], ["U1", "U2", "U3", "U4", "U5"], trials=3)
    assert PAPER_EVENTS_PER_TRIAL <= s.events_per_trial <= 2.5 * PAPER_EVENTS_PER_TRIAL
    assert 0.5 < s.alpha_pct < 10.0   # unsafe force is the exception within a trial
    assert 160.0 < s.peak_median_mN < 300.0
