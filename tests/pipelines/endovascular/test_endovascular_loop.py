"""The endovascular closed loop: the eye-hand servoing's avoiding manoeuvre (hand-counted actions),
the navigation study's episode logic on a hand-computable corridor simulator (success time = the
sum of the action durations, the time limit, a replayed sequence running out, conditions that do
not apply), and Table 1 / case III / recoveries from a hand-built episode frame."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from statsmodels.stats.proportion import proportion_confint

from datasets.endovascular.actions import ACTIONS, PULL, PUSH, ROTATE
from pipelines.closed_loop import run_episodes
from pipelines.families.endovascular import navigation, sim_api
from pipelines.families.endovascular.policies import FixedSequencePolicy, RandomPolicy
from pipelines.families.endovascular.servoing import AvoidSpec, EyeHandServo, avoid_sequence
from pipelines.families.endovascular.tables import case3_table, closed_loop_verdict, recoveries_table, summary_table, table1
from pipelines.statistics import wilson_interval


def test_avoid_sequence_pulls_then_rotates_whole_actions():
    assert avoid_sequence(AvoidSpec(3.0, 30.0), ACTIONS, PULL, ROTATE) == [PULL] * 5 + [ROTATE] * 5
    assert avoid_sequence(AvoidSpec(2.5, 150.0), ACTIONS, PULL, ROTATE) == [PULL] * 5 + [ROTATE] * 25  # ceil(2.5 / 0.6) = 5
    assert avoid_sequence(AvoidSpec(0.0, 6.0), ACTIONS, PULL, ROTATE) == [ROTATE]
    with pytest.raises(ValueError):
        AvoidSpec(-1.0, 0.0)


def test_servo_takes_the_most_probable_action_unless_the_force_mode_is_abnormal():
    probs = np.array([0.1, 0.6, 0.1, 0.1, 0.1])  # push_rotate most probable
    servo = EyeHandServo(lambda img: probs, lambda w: int(w[-1] > 0.5), ACTIONS, AvoidSpec(1.2, 12.0), window=4)
    img = np.zeros((8, 8), np.uint8)
    assert servo.decide(img, np.array([0.9, 0.9])) == 1          # fewer samples than the window: normal
    assert servo.decide(img, np.array([0.1, 0.1, 0.1, 0.1])) == 1
    high = np.array([0.1, 0.1, 0.1, 0.9])
    got = [servo.decide(img, high) for _ in range(4)]              # abnormal: 2 pulls, 2 rotations, queued
    assert got == [PULL, PULL, ROTATE, ROTATE]
    assert servo.n_avoid == 1
    assert servo.decide(img, high) == PULL and servo.n_avoid == 2  # still abnormal after the manoeuvre: avoid again
    assert [m for m, _ in servo.log] == [0, 0, 1, -1, -1, -1, 1]
    no_force = EyeHandServo(lambda img: probs, None, ACTIONS)
    assert no_force.decide(img, high) == 1


class CorridorSim:
    """A straight corridor: the tip moves +0.6 mm per push, -0.6 per pull; the target at ``target_mm``;
    x < 0 counts as a wrong branch; each action lasts 0.25 s; force = 0.1 N per sample, 9 samples per action."""

    def __init__(self, target_mm: float = 6.0, start_mm: float = 0.0) -> None:
        self.target_mm, self.start_mm = target_mm, start_mm
        self.phantom = type("P", (), {"id": "corridor-0"})()

    def reset(self, start) -> None:
        self.x, self.time_s, self.forces = float(start), 0.0, []

    def apply(self, a: int) -> None:
        self.x += ACTIONS[a].advance_mm
        self.time_s += 0.25
        self.forces.append(np.full(9, 0.1 * (1 + (a == PUSH))))

    def tip_xy(self) -> np.ndarray:
        return np.array([self.x, 0.0])

    def tip_track(self) -> np.ndarray:
        return np.zeros((0, 2))

    def force_history(self) -> np.ndarray:
        return np.concatenate(self.forces) if self.forces else np.zeros(0)

    def reached_target(self) -> bool:
        return self.x >= self.target_mm - 1e-9

    def in_wrong_branch(self) -> bool:
        return self.x < -1e-9


class Replay(FixedSequencePolicy):
    """A fixed sequence that applies to every case (the study's logic, not Yang's applicability)."""

    def applies(self, case: str) -> bool:
        return True


@pytest.fixture
def corridor(monkeypatch):
    sims = {}

    def make_sim(phantom, settings, seed):
        sims["last"] = CorridorSim()
        return sims["last"]

    monkeypatch.setattr(sim_api, "make_sim", make_sim)
    # the case's start: II(c) starts 1.2 mm inside the wrong branch (x < 0)
    monkeypatch.setattr(sim_api, "make_scenario", lambda ph, case, rng: -1.2 if case == "II(c)" else 0.0)
    monkeypatch.setattr(sim_api, "start_of", lambda scen: scen)
    monkeypatch.setattr(sim_api, "observe", lambda sim, settings, rng: np.zeros((4, 4), np.uint8))
    return sims


def _study(policies: dict, cases=("II(a)", "II(c)"), reps: int = 2, limit: float = 100.0, max_actions: int = 400) -> navigation.NavigationStudy:
    settings = sim_api.SimSettings(None, None, {})
    phantoms = {c: [type("P", (), {"id": f"ph-{c}"})()] for c in cases}
    return navigation.NavigationStudy(list(policies), list(cases), reps, 5, phantoms, lambda c: policies[c], settings, limit, max_actions)


def test_episode_records_success_time_limits_and_applicability(corridor):
    policies = {
        "pusher": Replay("II(a)", lambda ph: [PUSH] * 20),                  # replayed: 10 pushes reach 6 mm
        "short": Replay("II(a)", lambda ph: [PUSH] * 3),                    # runs out before the target
        "yang_I(a)": FixedSequencePolicy("I(a)", lambda ph: [PUSH] * 20),   # case I's sequence: not for case II
        "yang_II(a)": FixedSequencePolicy("II(a)", lambda ph: [PUSH] * 20), # case II(a)'s: for II(a), not II(c) (the paper's "-")
        "random": RandomPolicy(len(ACTIONS)),
    }
    study = _study(policies)
    frame = run_episodes(study, progress=False).frame()
    a = frame[(frame.condition == "pusher") & (frame.case == "II(a)")]
    assert a.success.all() and np.allclose(a.time_s, 10 * 0.25) and (a.n_actions == 10).all()
    c = frame[(frame.condition == "pusher") & (frame.case == "II(c)")]   # from -1.2 mm: 12 pushes, recovered from the wrong branch
    assert c.success.all() and np.allclose(c.time_s, 12 * 0.25)
    assert c.started_in_wrong_branch.all() and c.recovered.all() and not c.entered_wrong_branch.any()
    short = frame[frame.condition == "short"]
    assert not short.success.any() and (short.end == "sequence_ended").all() and np.allclose(short[short.case == "II(a)"].time_s, 0.75)
    yang = frame[frame.condition == "yang_I(a)"]
    assert not yang.applicable.any() and (yang.end == "not_applicable").all()
    y2 = frame[frame.condition == "yang_II(a)"]
    assert y2[y2.case == "II(a)"].applicable.all() and not y2[y2.case == "II(c)"].applicable.any()
    assert (frame.groupby(["case", "rep"]).seed.nunique() == 1).all()  # common random numbers: one seed per (case, rep)
    # the time limit and the action cap end an episode
    limited = run_episodes(_study({"pusher": Replay("II(a)", lambda ph: [PULL] * 500)}, ("II(a)",), 1, limit=2.0), progress=False).frame()
    assert not limited.success[0] and limited.time_s[0] == pytest.approx(2.0) and limited.end[0] == "time_limit"
    assert limited.entered_wrong_branch[0]
    capped = run_episodes(_study({"pusher": Replay("II(a)", lambda ph: [PULL] * 500)}, ("II(a)",), 1, max_actions=7), progress=False).frame()
    assert capped.n_actions[0] == 7 and capped.end[0] == "max_actions"


def test_condition_metrics_are_counts_and_means_of_the_records(corridor):
    policies = {"pusher": Replay("II(a)", lambda ph: [PUSH] * 20), "short": Replay("II(a)", lambda ph: [PUSH] * 3)}
    study = _study(policies)
    frame = run_episodes(study, progress=False).frame()
    s = study.summary(frame, {})
    assert s["success_rate.pusher"] == 1.0 and s["n_success.pusher"] == 4.0
    assert s["aot_s.pusher"] == pytest.approx((2 * 2.5 + 2 * 3.0) / 4)
    assert s["success_rate.short"] == 0.0 and np.isnan(s["aot_s.short"])
    assert s["success_rate.pusher.II_c"] == 1.0 and s["aot_s.pusher.II_c"] == pytest.approx(3.0)


def _row(cond, case, success, t, wrong=False, start_wrong=False, applicable=True, n_avoid=0, force=0.3):
    return {"condition": cond, "case": case, "success": success, "time_s": t, "applicable": applicable, "entered_wrong_branch": wrong,
            "started_in_wrong_branch": start_wrong, "n_avoid": n_avoid, "max_force_n": force}


def test_tables_in_the_papers_shape_from_a_hand_built_frame():
    frame = pd.DataFrame([
        _row("cnn_multi", "I(a)", True, 20.0), _row("cnn_multi", "I(a)", True, 30.0), _row("cnn_multi", "I(a)", False, 100.0, wrong=True),
        _row("cnn_multi", "I(b)", True, 40.0, wrong=True), _row("yang_I(a)", "I(a)", True, 21.0), _row("yang_I(a)", "I(b)", False, 60.0),
        _row("yang_I(a)", "II(a)", False, float("nan"), applicable=False), _row("cnn_multi", "II(c)", True, 50.0, start_wrong=True),
        _row("cnn_multi", "III(b)", True, 55.0, n_avoid=3, force=0.5), _row("cnn_multi", "III(b)", False, 100.0, n_avoid=6, force=0.7),
    ])
    t1 = table1(frame)
    med = t1[(t1["Test model"] == "Medical vessel model") & (t1["Training data"] == "Multi-data")].iloc[0]
    assert med["Case I(a) SR"] == f"67% (2/3) {_wilson(2, 3)}" and med["Case I(a) AOT (s)"] == "25.0 ± 7.1"
    assert med["Case I(b) SR"] == f"100% (1/1) {_wilson(1, 1)}" and med["Case I(b) AOT (s)"] == "40.0"
    yang = t1[(t1["Test model"] == "Medical vessel model") & (t1["Training data"] == "Case I(a) data")].iloc[0]
    assert yang["Case I(b) SR"] == f"0% (0/1) {_wilson(0, 1)}" and yang["Case I(b) AOT (s)"] == "-"
    assert not ((t1["Test model"] == "Designed vessel model") & (t1["Training data"] == "Case I(a) data")).any()  # not applicable there
    c3 = case3_table(frame).iloc[0]
    assert c3["Case III(b) SR"] == f"50% (1/2) {_wilson(1, 2)}" and c3["Case III AOT (s)"] == "55.0" and c3["avoiding attempts (range)"] == "3-6"
    rec = recoveries_table(frame)
    row = rec[rec["Method"].str.contains("Multi-data")].iloc[0]
    # counts with the Wilson 95 % interval: 1 of 2 -> [9-91] %, 1 of 1 -> [21-100] % (statsmodels' values, tested below)
    assert row["entered a wrong branch"] == 2 and row["recovered (reached the target) [95% CI]"] == "50% (1/2) [9-91]"
    assert row["recovered from the start [95% CI]"] == "100% (1/1) [21-100]"
    # cases I + II pooled with intervals, and the verdict compares intervals, not point values
    summ = summary_table(frame).set_index("Method")
    assert summ.loc["Our method (CNN servoing, BC), Multi-data", "Cases I + II SR [95% CI]"] == f"80% (4/5) {_wilson(4, 5)}"
    assert summ.loc["Our method (CNN servoing, BC), Multi-data", "Case III SR [95% CI]"] == f"50% (1/2) {_wilson(1, 2)}"
    many = pd.DataFrame([_row("cnn_multi", "I(a)", True, 20.0)] * 30 + [_row("push_servo", "I(a)", k < 5, 30.0) for k in range(30)])
    assert "is above" in closed_loop_verdict(many) and "beyond the episodes' noise" in closed_loop_verdict(many)
    few = pd.DataFrame([_row("cnn_multi", "I(a)", True, 20.0)] * 3 + [_row("push_servo", "I(a)", k < 1, 30.0) for k in range(3)])
    assert "overlapping" in closed_loop_verdict(few)   # 3/3 vs 1/3: the intervals overlap


def _wilson(k, n):
    lo, hi = proportion_confint(k, n, alpha=0.05, method="wilson")
    return f"[{100 * lo:.0f}-{100 * hi:.0f}]"


@pytest.mark.parametrize("k,n", [(0, 1), (0, 10), (3, 7), (10, 10), (53, 61), (200, 400)])
def test_wilson_interval_matches_statsmodels(k, n):
    assert wilson_interval(k, n) == pytest.approx(proportion_confint(k, n, alpha=0.05, method="wilson"), abs=1e-12)
    assert wilson_interval(k, n, 0.9) == pytest.approx(proportion_confint(k, n, alpha=0.1, method="wilson"), abs=1e-12)


def test_episodes_on_the_real_simulator_are_deterministic_and_share_their_start():
    """The study's contact with the simulator (sim_api): held-out phantoms of the composed config,
    a short expert and random episode of case II(a) run twice give the same records."""
    from pipelines.families.endovascular.policies import ExpertPolicy
    from tests.conftest import compose_cfg

    cfg = compose_cfg("evaluate", ["dataset=endovascular", "mode=navigation", "size=smoke"])
    phantoms = sim_api.held_out_phantoms(cfg, ["II(a)", "III(b)"], 0)
    assert [p.id for p in phantoms["III(b)"]] == ["medical-0p"] and all(p.plaques for p in phantoms["III(b)"])
    settings = sim_api.SimSettings.from_config(cfg)
    assert list(settings.render["size"]) == list(cfg.dataset.sizes.smoke.frame_hw)  # the images the smoke networks saw

    def study():
        policies = {"expert": ExpertPolicy(lambda rng: sim_api.make_planner(None, rng)), "random": RandomPolicy(len(ACTIONS))}
        return navigation.NavigationStudy(list(policies), ["II(a)"], 1, 9, {"II(a)": phantoms["II(a)"]}, lambda c: policies[c], settings, 100.0, 12)

    a, b = run_episodes(study(), progress=False).frame(), run_episodes(study(), progress=False).frame()
    pd.testing.assert_frame_equal(a, b)
    assert (a.n_actions == 12).all() and a.time_s.gt(0).all()
    with pytest.raises(ValueError, match="not a phantom instance"):
        sim_api.held_out_phantoms(cfg, ["II(a)"], 5)


def test_fewer_episodes_for_some_conditions_and_the_simulator_clock(corridor):
    """``episodes_of``: a condition runs fewer episodes per case than the study's reps (the rest are
    recorded as not run and left out of the rates); decision times come from the simulator's clock."""
    policies = {"pusher": Replay("II(a)", lambda ph: [PUSH] * 20), "random": RandomPolicy(len(ACTIONS))}
    settings = sim_api.SimSettings(None, None, {})
    phantoms = {"II(a)": [type("P", (), {"id": "ph"})()]}
    study = navigation.NavigationStudy(list(policies), ["II(a)"], 3, 5, phantoms, lambda c: policies[c], settings, 100.0, 400,
                                       max_reps={"random": 1}, plot_cfg={"case": "II(a)", "condition": "pusher"})
    result = run_episodes(study, progress=False)
    frame = result.frame()
    rnd = frame[frame.condition == "random"].sort_values("rep")
    assert list(rnd.applicable) == [True, False, False] and list(rnd.end[1:]) == ["not_run", "not_run"]
    assert frame[frame.condition == "pusher"].applicable.all()
    overall, _ = navigation.condition_rates(rnd)
    assert overall["n_episodes"] == 1.0
    trace = result.traces("pusher", "II(a)", 0)
    assert trace is not None and np.allclose(trace["decision_times"], 0.25 * np.arange(10))   # CorridorSim's clock: 0.25 s per action


def test_rotation_cap_takes_the_next_most_probable_action_after_max_rotations():
    """``max_rotations``: after k rotate decisions in a row the next normal decision is the most
    probable other action (here push_rotate, the second most probable), then rotating may resume;
    None keeps the paper's argmax; the queued avoiding rotations do not count."""
    probs = np.array([0.1, 0.3, 0.5, 0.05, 0.05])       # rotate first, push_rotate second
    capped = EyeHandServo(lambda img: probs, None, ACTIONS, max_rotations=3)
    got = [capped.decide(np.zeros((4, 4), np.uint8), np.zeros(0)) for _ in range(9)]
    assert got == [ROTATE, ROTATE, ROTATE, 1, ROTATE, ROTATE, ROTATE, 1, ROTATE]
    plain = EyeHandServo(lambda img: probs, None, ACTIONS)
    assert {plain.decide(np.zeros((4, 4), np.uint8), np.zeros(0)) for _ in range(50)} == {ROTATE}
    with pytest.raises(ValueError, match="max_rotations"):
        EyeHandServo(lambda img: probs, None, ACTIONS, max_rotations=0)
