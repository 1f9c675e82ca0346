"""Unsafe-force statistics of simulated open-loop trials, per ``Behaviour`` preset: what docs/families/scleral.md's
"Choices" compares with the paper, and what ``tests/datasets/scleral/test_scleral_behaviour.py`` checks.

``python -m pipelines.families.scleral.simulator_stats [trials per user]`` prints, for every preset,
unsafe events per trial, alpha (unsafe time %), peak |F| per event, event durations and the force
slope over the 500 ms before each onset, over the five validation users (U1-U5), condition C0.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np

from datasets.scleral.generate import trial_seed
from datasets.scleral.labels import force_magnitude
from datasets.scleral.simulator import BEHAVIOURS, USERS, Behaviour, run_trial
from pipelines.metrics.warning import unsafe_events

# The paper reports 132 unsafe events over its 100 validation trials (5 users x 4 conditions x 5
# repetitions; Table II: "2 events are not detected among 132 events"): 1.32 per trial with the
# warnings of C1-C3 pooled in. Its Tables I-III (alpha, beta, warning time) give no values in the text.
PAPER_EVENTS_PER_TRIAL = 132 / 100


@dataclass(frozen=True)
class UnsafeStats:
    """Pooled over trials: events per trial, alpha (%), median / 90th percentile peak |F| (mN) and
    event duration (s), median |F| rise over the 500 ms before an onset (mN), trial duration (s)."""

    trials: int
    events_per_trial: float
    alpha_pct: float
    peak_median_mN: float
    peak_p90_mN: float
    duration_median_s: float
    duration_p90_s: float
    rise_500ms_median_mN: float
    trial_s: float


def unsafe_stats(behaviour: Behaviour, users: list[str], trials: int, seed: int = 0, threshold_mN: float = 160.0,
                 merge_gap_ms: float = 100.0, fs: float = 200.0) -> UnsafeStats:
    """Statistics of ``trials`` open-loop trials per user (the store's seeds, so the store's trials)."""
    n_ev, unsafe, total, peaks, durs, rises, lengths = 0, 0, 0, [], [], [], []
    gap, pre = int(round(merge_gap_ms * fs / 1000)), int(round(0.5 * fs))
    for user in users:
        for i in range(trials):
            mag = force_magnitude(run_trial(USERS[user], trial_seed(seed, user, i), behaviour=behaviour)["force"])
            ev = unsafe_events(mag, threshold_mN, gap)
            n_ev += len(ev)
            unsafe += int((mag > threshold_mN).sum())
            total += len(mag)
            lengths.append(len(mag) / fs)
            for s, e in ev:
                peaks.append(float(mag[s:e].max()))
                durs.append((e - s) / fs)
                if s >= pre:
                    rises.append(float(mag[s] - mag[s - pre]))
    n = len(users) * trials
    q = lambda a, p: float(np.percentile(a, p)) if len(a) else float("nan")  # noqa: E731
    return UnsafeStats(n, n_ev / n, 100.0 * unsafe / total, q(peaks, 50), q(peaks, 90), q(durs, 50), q(durs, 90),
                       q(rises, 50), float(np.mean(lengths)))


def main(argv: list[str]) -> None:
    trials = int(argv[0]) if argv else 10
    users = ["U1", "U2", "U3", "U4", "U5"]
    print(f"open-loop (C0) trials of {', '.join(users)}, {trials} each; paper: {PAPER_EVENTS_PER_TRIAL:.2f} events per trial (C0-C3 pooled)")
    print("| preset | events / trial | alpha % | peak median / p90 mN | duration median / p90 s | rise in 500 ms before onset mN | trial s |")
    print("|---|---|---|---|---|---|---|")
    for name, b in BEHAVIOURS.items():
        s = unsafe_stats(b, users, trials)
        print(f"| {name} | {s.events_per_trial:.2f} | {s.alpha_pct:.2f} | {s.peak_median_mN:.0f} / {s.peak_p90_mN:.0f} | "
              f"{s.duration_median_s:.2f} / {s.duration_p90_s:.2f} | {s.rise_500ms_median_mN:.0f} | {s.trial_s:.1f} |")


if __name__ == "__main__":
    main(sys.argv[1:])
