"""DAgger: the generic loop (beta schedule, aggregation, per-round resume, round selection) on
hand-computable hooks, and the endovascular mixture policy on the real simulator (learner-visited
states, each labelled by the memoryless expert, recomputed by a second, state-by-state replay)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pipelines.dagger import BetaSchedule, RoundResult, load_rounds, run_dagger, select_round


def test_beta_schedule_decays_from_start():
    s = BetaSchedule(0.5, 0.5)
    assert [s.beta(i) for i in (1, 2, 3)] == [0.5, 0.25, 0.125]
    assert BetaSchedule(1.0, 0.0).beta(1) == 1.0 and BetaSchedule(1.0, 0.0).beta(2) == 0.0   # Ross et al.'s pure first round
    with pytest.raises(ValueError, match="count from 1"):
        s.beta(0)
    with pytest.raises(ValueError, match="in \\[0, 1\\]"):
        BetaSchedule(1.5, 0.5)


class Hooks:
    """Hand-computable hooks: the 'learner' is a number in its checkpoint file; a round collects
    10 * round states, training sets learner = previous + number of aggregated data sets, the
    validation success is learner / 10. ``crash_in`` raises in that round's training once."""

    def __init__(self, crash_in: int | None = None) -> None:
        self.crash_in, self.calls = crash_in, []

    def collect(self, learner, beta, round_, out):
        self.calls.append(("collect", round_))
        out.parent.mkdir(parents=True, exist_ok=True)
        np.savez(out, n=np.array([10 * round_]), beta=np.array([beta]), learner=np.array([float(learner.read_text())]))
        return {"n_states": 10.0 * round_}

    def train(self, datasets, init, round_, folder):
        self.calls.append(("train", round_))
        if self.crash_in == round_:
            self.crash_in = None
            raise RuntimeError("killed")
        folder.mkdir(parents=True, exist_ok=True)
        ckpt = folder / "best.ckpt"
        ckpt.write_text(str(float(init.read_text()) + len(datasets)))
        return ckpt, {"n_datasets": float(len(datasets))}

    def evaluate(self, learner, round_):
        return {"val_success_rate": min(1.0, float(learner.read_text()) / 10)}


def test_rounds_aggregate_every_earlier_data_set_and_resume_after_a_kill(tmp_path):
    bc = tmp_path / "bc.ckpt"
    bc.write_text("1")
    whole = run_dagger(Hooks(), bc, 3, BetaSchedule(0.5, 0.5), tmp_path / "a", "fp")
    assert [r.round for r in whole] == [0, 1, 2, 3]
    assert [r.metrics["n_datasets"] for r in whole[1:]] == [1.0, 2.0, 3.0]            # D_1 .. D_i aggregated
    assert [r.n_aggregated for r in whole] == [0, 10, 30, 60]
    assert [r.val_success for r in whole] == pytest.approx([0.1, 0.2, 0.4, 0.7])      # 1, +1, +2, +3
    assert [r.beta for r in whole[1:]] == [0.5, 0.25, 0.125]
    assert float(np.load(tmp_path / "a/round_2/states.npz")["learner"][0]) == 2.0      # round 2 rolled out round 1's learner
    hooks = Hooks(crash_in=2)
    with pytest.raises(RuntimeError, match="killed"):
        run_dagger(hooks, bc, 3, BetaSchedule(0.5, 0.5), tmp_path / "b", "fp")
    assert [r.round for r in load_rounds(tmp_path / "b")] == [0, 1]
    resumed = run_dagger(hooks, bc, 3, BetaSchedule(0.5, 0.5), tmp_path / "b", "fp")
    def rows(rs):   # as text: round 0's beta is NaN
        return json.dumps([(r.round, r.beta, r.n_states, r.n_aggregated, r.metrics) for r in rs])

    assert rows(resumed) == rows(whole)
    # round 2's data set was kept from the killed attempt: collected once, trained twice
    assert hooks.calls.count(("collect", 2)) == 1 and hooks.calls.count(("train", 2)) == 2 and hooks.calls.count(("collect", 1)) == 1
    # more rounds extend a finished run (round 4 only is new); round 0's checkpoint is the initial one
    # wherever it lies now (the checkout may move)
    more = Hooks()
    moved = tmp_path / "moved_bc.ckpt"
    moved.write_text("1")
    assert json.loads((tmp_path / "b/rounds.json").read_text())["rounds"][0]["checkpoint"] == "initial"
    longer = run_dagger(more, moved, 4, BetaSchedule(0.5, 0.5), tmp_path / "b", "fp")
    assert [r.round for r in longer] == [0, 1, 2, 3, 4] and more.calls == [("collect", 4), ("train", 4)]
    assert rows(longer[:4]) == rows(whole)
    # a collection killed between its states and its stats (written last) is done again
    redo = Hooks(crash_in=1)
    with pytest.raises(RuntimeError, match="killed"):
        run_dagger(redo, bc, 1, BetaSchedule(0.5, 0.5), tmp_path / "c", "fp")
    (tmp_path / "c/round_1/states.json").unlink()
    run_dagger(redo, bc, 1, BetaSchedule(0.5, 0.5), tmp_path / "c", "fp")
    assert redo.calls.count(("collect", 1)) == 2
    # another configuration starts afresh; resume=False too
    again = Hooks()
    run_dagger(again, bc, 1, BetaSchedule(0.5, 0.5), tmp_path / "b", "other")
    assert again.calls == [("collect", 1), ("train", 1)] and not (tmp_path / "b/round_3").exists()
    assert json.loads((tmp_path / "b/rounds.json").read_text())["fingerprint"] == "other"


def test_the_round_of_best_validation_success_is_selected_latest_on_a_tie():
    rounds = [RoundResult(i, 0.5, f"r{i}", 0, 0, {"val_success_rate": v}) for i, v in enumerate([0.5, 0.8, 0.8, float("nan")])]
    assert select_round(rounds).round == 2
    assert select_round(rounds[:1]).round == 0
    with pytest.raises(ValueError):
        select_round([])


def test_mixture_policy_labels_every_visited_state_with_the_memoryless_expert():
    """A planted learner that always pushes (beta = 0) drives the wire off the expert's path; every
    decision's image is kept with the expert's label, and the labels equal a second computation: the
    same episode replayed step by step with a fresh expert planner per state. With beta = 1 the
    expert's labels are what is executed."""
    from datasets.endovascular.actions import PUSH
    from datasets.endovascular.planner import ExpertPlanner
    from pipelines.closed_loop import run_episodes
    from pipelines.families.endovascular import navigation, sim_api
    from pipelines.families.endovascular.policies import DaggerPolicy, Networks, ServoPolicy
    from pipelines.families.endovascular.servoing import AvoidSpec
    from tests.conftest import compose_cfg

    cfg = compose_cfg("evaluate", ["dataset=endovascular", "mode=navigation", "size=smoke"])
    settings = sim_api.SimSettings.from_config(cfg)
    phantoms = {"II(b)": sim_api.held_out_phantoms(cfg, ["II(b)"], 1)["II(b)"][:1]}

    def study(beta):
        push = Networks(None, None, (16, 16), constant_action=PUSH)
        policy = DaggerPolicy(ServoPolicy({"multi": push}, sim_api.actions(), AvoidSpec(), by_case_group=False),
                              lambda rng: sim_api.make_planner("steady", rng), beta)
        return navigation.NavigationStudy(["dagger"], ["II(b)"], 1, 3, phantoms, lambda c: policy, settings, 100.0, 40, keep_all_traces=True)

    s = study(0.0)
    eps = run_episodes(s, progress=False)
    key = eps.keys[0]
    trace = eps.traces.kept[key]
    data = trace["policy_data"]
    n = int(eps.records[key]["n_actions"])
    assert n == len(data["labels"]) == len(data["images"]) == 40
    assert (trace["actions"] == PUSH).all() and not data["executed_expert"].any()
    assert data["images"].shape[1:] == tuple(settings.render["size"])
    # the second computation: replay the pushes, label each state with a new planner (no memory at all)
    ph = phantoms["II(b)"][0]
    scen = sim_api.make_scenario(ph, "II(b)", np.random.default_rng(key.seed))
    sim = sim_api.make_sim(ph, settings, key.seed + 1)
    sim.reset(sim_api.start_of(scen))
    expected, events_from, last_tip = [], 0, None
    for _ in range(n):
        expected.append(ExpertPlanner("steady", np.random.default_rng(0)).label(sim, events_from, last_tip))
        events_from, last_tip = len(sim.event_history()), sim.tip_xy().copy()
        sim.apply(PUSH)
    assert data["labels"].tolist() == expected
    assert (data["labels"] != PUSH).any()            # the expert would have done otherwise: states off its path
    s1 = study(1.0)
    eps1 = run_episodes(s1, progress=False)
    t1 = eps1.traces.kept[eps1.keys[0]]
    assert t1["policy_data"]["executed_expert"].all() and t1["actions"].tolist() == t1["policy_data"]["labels"].tolist()


def test_memoryless_label_ignores_the_planners_queue_and_history():
    """``label`` clears the decision state: a planner with a queued avoid manoeuvre labels the state
    as a fresh planner does, and labelling twice gives the same action."""
    from datasets.endovascular.actions import PULL
    from datasets.endovascular.phantom import make_phantom
    from datasets.endovascular.physics import GuidewireSim
    from datasets.endovascular.planner import ExpertPlanner
    from datasets.endovascular.scenario import make_scenario

    ph = make_phantom("designed_1", 1, 0)
    sim = GuidewireSim(ph, None, 1)
    sim.reset(make_scenario(ph, "II(a)", np.random.default_rng(0)).start)
    busy = ExpertPlanner("steady", np.random.default_rng(1))
    busy._queue = [PULL] * 5
    assert busy.act(sim) == PULL
    fresh = ExpertPlanner("steady", np.random.default_rng(2)).label(sim, 0, None)
    assert busy.label(sim, 0, None) == fresh == busy.label(sim, 0, None)
