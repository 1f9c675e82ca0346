"""The scleral simulator: seeded, physically consistent, unsafe force from motion, responsive to warnings."""

import numpy as np
import pytest

from datasets.scleral.fbg import FBGCalibration, force_from_shifts
from datasets.scleral.labels import force_magnitude
from datasets.scleral.simulator import USERS, AlarmJudge, AlarmResponse, VesselFollowingTrial, run_trial
from pipelines.metrics.warning import unsafe_events


@pytest.mark.slow
def test_same_seed_same_trial_and_seeds_differ():
    a, b, c = run_trial(USERS["U1"], 5), run_trial(USERS["U1"], 5), run_trial(USERS["U1"], 6)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    assert len(a["time"]) != len(c["time"]) or not np.array_equal(a["force"], c["force"])


def test_force_channel_is_eq7_of_the_fbg_channel_and_close_to_truth():
    rec = run_trial(USERS["U0"], 1)
    np.testing.assert_allclose(rec["force"], force_from_shifts(rec["fbg"].astype(float), FBGCalibration()), atol=1e-2)
    err = rec["force"] - rec["force_true"]
    rmse = float(np.sqrt(np.mean(np.sum(err**2, axis=1))))
    assert 1.0 < rmse < 4.0  # FBG noise of the order of the paper's 2.3 mN
    assert np.all(np.diff(rec["time"]) > 0) and abs(np.median(np.diff(rec["time"])) - 0.005) < 1e-9
    assert rec["depth"].max() > 10 and rec["depth"][0] < 1 and rec["depth"][-1] < 1  # insert ... retract


@pytest.mark.slow
def test_unsafe_excursions_arise_at_a_realistic_rate():
    alphas, events, lead_rises = [], [], []
    for seed in range(6):
        rec = run_trial(USERS["U0"], 100 + seed)
        mag = force_magnitude(rec["force_true"])
        alphas.append(np.mean(mag > 160))
        ev = unsafe_events(mag, 160, 20)
        events.append(len(ev))
        for onset, _ in ev:
            if onset > 100:
                lead_rises.append(mag[onset] - mag[onset - 100])  # force 500 ms before the onset
    assert 0.005 < np.mean(alphas) < 0.2
    assert 0.5 < np.mean(events) < 10
    # the force ramps up before an event (predictable), it does not jump from rest
    assert np.median(lead_rises) > 20


def test_a_warning_makes_the_user_back_off():
    """An oracle that warns 300 ms before every C0 event lowers the unsafe time of the same trial."""
    base = run_trial(USERS["U3"], 7)
    mag = force_magnitude(base["force_true"])
    future = np.zeros(len(mag), bool)
    for onset, _ in unsafe_events(mag, 160, 20):
        future[max(0, onset - 60) : onset] = True
    k = iter(range(10**6))
    warned = run_trial(USERS["U3"], 7, warning_fn=lambda f: bool(future[min(next(k), len(future) - 1)]))
    assert np.mean(force_magnitude(warned["force_true"]) > 160) < 0.7 * np.mean(mag > 160)


def test_step_api_and_end_of_trial():
    trial = VesselFollowingTrial(USERS["U2"], 3)
    n = 0
    while not trial.done:
        f = trial.step(False)
        assert f.shape == (2,)
        n += 1
    assert n == len(trial.record()["time"])
    try:
        trial.step(False)
    except RuntimeError as exc:
        assert "finished" in str(exc)
    else:
        raise AssertionError("stepping a finished trial must fail")


def _run(user, seed, warning_fn, response):
    trial = VesselFollowingTrial(user, seed, response=response)
    warning = False
    while not trial.done:
        warning = bool(warning_fn(trial.step(warning), trial.k))
    return trial


@pytest.mark.slow
def test_false_alarms_cost_time_and_erode_compliance():
    """A 0.1 s alarm every 2 s whatever the force: with a pause per heeded alarm the trial takes longer,
    and with probability-matched compliance the user heeds fewer alarms as they are judged false."""
    def nuisance(force, k):
        return k % 400 < 20

    free = _run(USERS["U1"], 5, nuisance, AlarmResponse())
    paused = _run(USERS["U1"], 5, nuisance, AlarmResponse(pause_s=1.0))
    assert free.alarms_heeded == free.alarms_heard > 5  # the default user heeds every alarm
    assert paused.k > free.k + 0.5 * 200 * paused.alarms_heeded  # each heeded alarm adds ~1 s (200 samples)
    wary = _run(USERS["U1"], 5, nuisance, AlarmResponse(trust_prior=1.0, unsafe_mN=1e9))  # every alarm judged false
    assert wary.alarms_judged_false >= wary.alarms_heard - 1
    assert wary.alarms_heeded < 0.7 * wary.alarms_heard
    # compliance by hand: 1 prior genuine, judged alarms all false -> 1 / (1 + n) over the memory
    assert wary.compliance(wary.k / 200.0) == pytest.approx(1.0 / (1.0 + len([t for t, _ in wary.judge.judged if wary.k / 200.0 - t <= 30.0])))


def _judge_stream(force_mN, heard, response=None, dt=0.005):
    """Feed a hand-made perceived-force stream (mN, one value a sample) and heard-warning stream to an
    ``AlarmJudge``; return its judgements (genuine flags, in order), the last one closed at the end."""
    judge = AlarmJudge(response or AlarmResponse(), dt)
    prev = False
    for k, (f, h) in enumerate(zip(force_mN, heard, strict=True)):
        judge.step(h and not prev, h, f, k * dt)
        prev = h
    if judge._running:
        judge._close(len(force_mN) * dt)
    return [g for _, g in judge.judged]


def _alarm(n, start, length):
    h = np.zeros(n, bool)
    h[start:start + length] = True
    return h


def test_alarm_judge_working_early_warning_is_genuine():
    """An early warning that works: the perceived force rises at 150 mN/s from 60 mN (projected 0.5 s
    ahead: >= 160 mN within the cue window) and the user's back-off makes it fall from 120 mN: genuine,
    although no unsafe force (nor the old rule's 128 mN) was ever seen."""
    dt, n = 0.005, 600
    t = np.arange(n) * dt
    f = np.where(t < 1.0, 60.0, np.where(t < 1.4, 60.0 + 150.0 * (t - 1.0), 120.0 - 100.0 * (t - 1.4)))
    assert f.max() < 128.0
    assert _judge_stream(f, _alarm(n, 200, 30)) == [True]


def test_alarm_judge_flat_force_far_from_the_level_is_false():
    f = np.full(600, 60.0) + np.random.default_rng(0).normal(0, 1.5, 600)  # sensor-noise-sized wiggle
    assert _judge_stream(f, _alarm(600, 200, 30)) == [False]


def test_alarm_judge_threshold_alarm_at_the_level_follows_its_cue():
    """A C1m-style alarm: it sounds at ~141 mN. Force falling from there -> false (the old rule, perceived
    force > 128 mN, called it genuine by construction); force still rising at 60 mN/s -> genuine (141 +
    0.5 s x 60 >= 160); force going on to 165 mN (an unsafe deformation seen) -> genuine."""
    dt, n = 0.005, 600
    t = np.arange(n) * dt
    falling = np.where(t < 1.0, 141.0 + 20.0 * (t - 1.0), 141.0 - 40.0 * (t - 1.0))
    rising = np.where(t < 1.2, 141.0 + 60.0 * (t - 1.0), 153.0 - 40.0 * (t - 1.2))
    unsafe = np.where(t < 1.0, 141.0, np.minimum(141.0 + 30.0 * (t - 1.0), 165.0))  # reaches 160 mN 0.63 s after the onset
    assert falling.max() < 160.0 and rising.max() < 160.0
    heard = _alarm(n, 200, 30)
    assert _judge_stream(falling, heard) == [False]
    assert _judge_stream(rising, heard) == [True]
    assert _judge_stream(unsafe, heard) == [True]


def test_alarm_judge_cue_only_counts_in_its_window_and_each_alarm_is_judged_once():
    """A rise that starts 1 s after the onset (outside the 0.4 s cue window) and never reaches the level
    does not make the alarm genuine; two alarms 2 s apart give two judgements, the first closed at the
    second's onset at the latest."""
    dt, n = 0.005, 1000
    t = np.arange(n) * dt
    late = np.where(t < 1.5, 60.0, np.minimum(60.0 + 200.0 * (t - 1.5), 150.0))
    heard = _alarm(n, 100, 20) | _alarm(n, 320, 20)  # onsets at 0.5 s and 1.6 s (80 mN, rising at 200 mN/s)
    assert _judge_stream(late, heard) == [False, True]


def test_a_chattering_alarm_is_one_decision_and_one_judgement():
    """Rises of the warning 50 ms apart: with rearm_s = 0.1 s they are one alarm (one onset, one heed
    decision, one judgement); with 0 each rise is an alarm of its own."""
    def chatter(force, k):
        return 400 <= k < 480 and k % 10 < 5  # 25 ms on, 25 ms off for 0.4 s

    one = _run(USERS["U1"], 5, chatter, AlarmResponse(rearm_s=0.1))
    many = _run(USERS["U1"], 5, chatter, AlarmResponse())
    assert one.alarms_heard == 1 and len(one.judge.judged) == 1
    assert many.alarms_heard == 8 and len(many.judge.judged) == 8


@pytest.mark.slow
def test_two_simulation_processes_write_the_smoke_store_of_one(smoke_store, tmp_path):
    """The store simulated in 2 processes equals the one simulated in this process: the same
    recordings in the same order, the same channels and metadata."""
    from datasets.scleral.generate import simulate_store
    from datasets.store.reader import open_store

    one = open_store(smoke_store)
    two = open_store(simulate_store(tmp_path / "two.h5", "U0", 6, ["U1", "U2"], 1, seed=0, progress=False, workers=2))
    assert two.recording_ids == one.recording_ids
    for rid in one.recording_ids:
        for ch in ("time", "force", "fbg", "force_true", "depth", "sim_state"):
            assert np.array_equal(two.read(rid, ch), one.read(rid, ch)), (rid, ch)
    assert two.manifest.equals(one.manifest)
