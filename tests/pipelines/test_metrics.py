"""Warning metrics against hand-computed cases and scikit-learn-free confusion counts."""

import numpy as np
import pytest

from pipelines.metrics.warning import classification_metrics, event_counts, hold_status, runs, unsafe_events

FS = 10.0  # 10 Hz keeps the hand arithmetic readable


def stream(n, unsafe=(), warn=()):
    mag = np.full(n, 100.0)
    w = np.zeros(n, bool)
    for s, e in unsafe:
        mag[s:e] = 200.0
    for s, e in warn:
        w[s:e] = True
    return mag, w


def test_runs_and_event_merging():
    assert runs(np.array([0, 1, 1, 0, 1, 0, 0, 1], bool)).tolist() == [[1, 3], [4, 5], [7, 8]]
    mag, _ = stream(40, unsafe=[(5, 8), (9, 12), (20, 22)])
    assert unsafe_events(mag, 160, merge_gap=2).tolist() == [[5, 12], [20, 22]]
    assert unsafe_events(mag, 160, merge_gap=1).tolist() == [[5, 8], [9, 12], [20, 22]]


def test_hand_computed_events():
    # events at 10 and 30; horizon 5 samples (0.5 s)
    # warning 7..11 predicts event 1 (3 samples = 0.3 s early); event 2 has a warning at 22..24 only,
    # which ends 6 samples before the onset: outside [25, 30] -> missed, and a false alarm? no: the
    # event starts 6 samples after the warning's end, beyond the horizon -> false alarm.
    # warning 50..52 has no unsafe sample within 5 samples after -> false alarm.
    mag, w = stream(60, unsafe=[(10, 14), (30, 33)], warn=[(7, 11), (22, 24), (50, 52)])
    c = event_counts(mag, w, FS, 160, lookback=5, merge_gap=2, reaction=3)
    s = c.summary()
    assert (c.n_events, c.n_predicted, c.n_warnings, c.n_false_alarms) == (2, 1, 3, 2)
    assert c.warning_times_s == pytest.approx([0.3])
    assert s["beta"] == 0.5
    assert s["beta_react"] == 0.5  # lead 3 samples >= reaction 3
    assert event_counts(mag, w, FS, 160, lookback=5, merge_gap=2, reaction=4).summary()["beta_react"] == 0.0
    assert s["warnings_per_min"] == pytest.approx(3 / (60 / FS / 60)) and s["warning_share"] == pytest.approx(8 / 60)
    assert s["alpha"] == pytest.approx(7 / 60)
    assert s["false_alarms_per_min"] == pytest.approx(2 / (60 / FS / 60))


def test_warning_time_is_clipped_to_the_lookback_and_a_warning_at_onset_is_no_prediction():
    mag, w = stream(40, unsafe=[(20, 25)], warn=[(2, 21)])
    c = event_counts(mag, w, FS, 160, lookback=5, merge_gap=2)
    assert c.warning_times_s == pytest.approx([0.5]) and c.n_false_alarms == 0
    # an instantaneous alarm rising at the onset sample itself: a reaction, not a prediction (and not false)
    mag, w = stream(40, unsafe=[(20, 25)], warn=[(20, 25)])
    c = event_counts(mag, w, FS, 160, lookback=5, merge_gap=2)
    assert c.n_predicted == 0 and c.warning_times_s == [] and c.n_false_alarms == 0
    # one sample before the onset: predicted with a lead of 1 / fs, too short to react to in 2 samples
    mag, w = stream(40, unsafe=[(20, 25)], warn=[(19, 25)])
    c = event_counts(mag, w, FS, 160, lookback=5, merge_gap=2, reaction=2)
    assert c.warning_times_s == pytest.approx([0.1]) and c.n_react == 0 and c.summary()["beta"] == 1.0
    mag, w = stream(40, unsafe=[(20, 25)], warn=[(21, 25)])
    c = event_counts(mag, w, FS, 160, lookback=5, merge_gap=2)
    assert c.n_predicted == 0 and c.n_false_alarms == 0  # late warning: not a prediction, not false


def test_always_on_warning_has_beta_one_but_is_caught_by_precision():
    mag, w = stream(100, unsafe=[(40, 45)], warn=[(0, 100)])
    c = event_counts(mag, w, FS, 160, lookback=5, merge_gap=2)
    assert c.summary()["beta"] == 1.0
    y = np.zeros(100)
    y[35:45] = 1
    m = classification_metrics(y, np.ones(100))
    assert m["precision"] == pytest.approx(0.1) and m["recall"] == 1.0


def test_classification_metrics_by_hand():
    y = np.array([0, 0, 1, 1, 1, 0])
    p = np.array([0.1, 0.6, 0.7, 0.4, 0.9, 0.2])
    m = classification_metrics(y, p)
    tp, fp, fn = 2, 1, 1
    assert m["precision"] == pytest.approx(tp / (tp + fp))
    assert m["recall"] == pytest.approx(tp / (tp + fn))
    assert m["f1"] == pytest.approx(2 * tp / (2 * tp + fp + fn))
    # AUROC by pair counting: positives (0.7, 0.4, 0.9) vs negatives (0.1, 0.6, 0.2)
    pairs = [(a > b) + 0.5 * (a == b) for a in (0.7, 0.4, 0.9) for b in (0.1, 0.6, 0.2)]
    assert m["auroc"] == pytest.approx(np.mean(pairs))


def test_hold_status():
    out = hold_status(12, np.array([2, 5, 9]), np.array([True, False, True]))
    assert out.tolist() == [False, False, True, True, True, False, False, False, False, True, True, True]


def _reference_event_counts(mag, warn, fs, threshold, lookback, merge_gap, reaction):
    """A second implementation of the docstring's definitions, one sample at a time (the loop the
    vectorised RecordingEvents.count replaced)."""
    unsafe = mag > threshold
    events, t = [], 0
    while t < len(mag):                                 # maximal unsafe runs, merged across short gaps
        if unsafe[t]:
            s = t
            while t < len(mag) and unsafe[t]:
                t += 1
            if events and s - events[-1][1] < merge_gap:
                events[-1][1] = t
            else:
                events.append([s, t])
        else:
            t += 1
    wruns, t = [], 0
    while t < len(warn):
        if warn[t]:
            s = t
            while t < len(warn) and warn[t]:
                t += 1
            wruns.append((s, t))
        else:
            t += 1
    leads, prev_end = [], 0
    for onset, end in events:
        lo = max(prev_end, onset - lookback, 0)
        last = max((i for i in range(lo, onset) if warn[i]), default=None)
        if last is not None:
            start = next(s for s, e in wruns if s <= last < e)
            leads.append(onset - max(lo, start))
        prev_end = end
    false = sum(1 for s, e in wruns if not unsafe[s:min(len(mag), e + lookback)].any())
    return len(events), leads, sum(lead >= reaction for lead in leads), len(wruns), false


@pytest.mark.parametrize("seed", range(6))
def test_vectorised_event_counts_equal_a_sample_by_sample_reference(seed):
    rng = np.random.default_rng(seed)
    n = 400
    mag = 150 + 30 * np.sin(np.arange(n) / rng.uniform(5, 20)) + rng.normal(0, 8, n)
    for p in (0.02, 0.2, 0.6):
        warn = rng.random(n) < p
        warn[:3] = seed % 2 == 0                         # warnings at the very start, or none
        c = event_counts(mag, warn, FS, 160, lookback=12, merge_gap=4, reaction=3)
        n_events, leads, n_react, n_warnings, false = _reference_event_counts(mag, warn, FS, 160, 12, 4, 3)
        assert (c.n_events, c.n_predicted, c.n_react, c.n_warnings, c.n_false_alarms) == (n_events, len(leads), n_react, n_warnings, false)
        assert c.warning_times_s == [lead / FS for lead in leads]


def test_held_status_equals_hold_status_for_every_status():
    from pipelines.metrics.warning import HeldStatus

    ends = np.array([9, 2, 5, 14])                       # unsorted emission indices
    held = HeldStatus(16, ends)
    rng = np.random.default_rng(0)
    for _ in range(5):
        status = rng.random(4) < 0.5
        expected = np.zeros(16, bool)
        for t in range(16):                              # the latest emission at or before t
            past = [(e, s) for e, s in zip(ends, status, strict=True) if e <= t]
            expected[t] = max(past)[1] if past else False
        assert np.array_equal(held(status), expected) and np.array_equal(hold_status(16, ends, status), expected)
