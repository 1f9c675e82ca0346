"""The scleral simulator: seeded, physically consistent, unsafe force from motion, responsive to warnings."""

import numpy as np

from datasets.scleral.fbg import FBGCalibration, force_from_shifts
from datasets.scleral.labels import force_magnitude
from datasets.scleral.simulator import USERS, VesselFollowingTrial, run_trial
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
