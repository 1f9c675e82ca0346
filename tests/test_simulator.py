"""The scleral simulator: seeded, physically consistent, unsafe force from motion, responsive to warnings."""

import numpy as np
import pytest

from datasets.scleral.fbg import FBGCalibration, force_from_shifts
from datasets.scleral.labels import force_magnitude
from datasets.scleral.simulator import USERS, AlarmResponse, VesselFollowingTrial, run_trial
from pipelines.metrics.warning import unsafe_events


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


def test_false_alarms_cost_time_and_erode_compliance():
    """A 0.1 s alarm every 2 s whatever the force: with a pause per heeded alarm the trial takes longer,
    and with probability-matched compliance the user heeds fewer alarms as they are judged false."""
    def nuisance(force, k):
        return k % 400 < 20

    free = _run(USERS["U1"], 5, nuisance, AlarmResponse())
    paused = _run(USERS["U1"], 5, nuisance, AlarmResponse(pause_s=1.0))
    assert free.alarms_heeded == free.alarms_heard > 5  # the default user heeds every alarm
    assert paused.k > free.k + 0.5 * 200 * paused.alarms_heeded  # each heeded alarm adds ~1 s (200 samples)
    wary = _run(USERS["U1"], 5, nuisance, AlarmResponse(trust_prior=1.0, genuine_mN=1e9))  # every alarm judged false
    assert wary.alarms_judged_false >= wary.alarms_heard - 1
    assert wary.alarms_heeded < 0.7 * wary.alarms_heard
    # compliance by hand: 1 prior genuine, judged alarms all false -> 1 / (1 + n) over the memory
    assert wary.compliance(wary.k / 200.0) == pytest.approx(1.0 / (1.0 + len([t for t, _ in wary._judged if wary.k / 200.0 - t <= 30.0])))
