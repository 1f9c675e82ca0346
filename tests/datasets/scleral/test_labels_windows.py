"""Labels against hand-computed cases and a brute-force loop; windows against naive slicing."""

import numpy as np

from datasets.scleral.labels import future_exceed_fraction, warning_labels
from datasets.windows import WindowSet, WindowSpec, window_ends


def test_hand_computed_labels():
    mag = np.array([0, 0, 200, 200, 0, 0, 0, 0, 0, 0], float)
    # horizon 4, more than 25 % above 160 => at least 2 of the next 4 samples above
    labels, valid = warning_labels(mag, 160, 4, 0.25)
    #            t: 0  1  2  3  4  5  6  7  8  9
    expected = [1, 1, 0, 0, 0, 0, 0, 0, 0, 0]
    assert list(valid) == [True] * 6 + [False] * 4
    assert list(labels) == expected
    # exactly 10 % is not "more than 10 %"
    lab, _ = warning_labels(np.r_[np.zeros(5), 200.0, np.zeros(20)], 160, 10, 0.1)
    assert lab.sum() == 0


def test_fraction_matches_brute_force():
    rng = np.random.default_rng(3)
    mag = rng.uniform(100, 220, 300)
    frac = future_exceed_fraction(mag, 160, 25)
    for t in range(300):
        if t + 25 < 300:
            assert frac[t] == np.mean(mag[t + 1 : t + 26] > 160)
        else:
            assert np.isnan(frac[t])


def test_window_ends_and_gather():
    spec = WindowSpec(history=4, stride=3)
    assert spec.span == 10
    ends = window_ends(30, spec, horizon=5, step=2)
    assert ends[0] == 9 and ends[-1] <= 24 and np.all(np.diff(ends) == 2)
    rng = np.random.default_rng(0)
    recs = {f"r{i}": rng.normal(size=(30 + 7 * i, 3)).astype(np.float32) for i in range(3)}

    def load(rid):
        f = recs[rid]
        return f, f[:, 0].copy(), window_ends(len(f), spec, 5, 2)

    ws = WindowSet(list(recs), load, spec)
    batch = ws.__getitems__(list(range(len(ws))))
    for i in range(len(ws)):
        rid = ws.rec_ids[int(batch["rec"][i])]
        t = int(batch["t"][i])
        np.testing.assert_array_equal(batch["x"][i].numpy(), recs[rid][t - 9 : t + 1 : 3])
        assert batch["y"][i] == recs[rid][t, 0]
