"""Seeded simulation jobs in parallel processes, their results in job order (so a store written from
them is the same for any number of processes)."""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any, TypeVar

T = TypeVar("T")


def ordered_map(fn: Callable[[Any], T], jobs: Sequence[Any], workers: int = 1) -> Iterator[T]:
    """``fn(job)`` of every job, in job order: in this process (``workers`` <= 1, a single job, or a
    process whose start method is a launcher's own, e.g. a joblib / loky worker of a Hydra sweep, whose
    spawned children could not start) or in ``workers`` spawned processes (``fn`` a module-level
    function; each job carries its own seed, so the results are the same either way)."""
    own = multiprocessing.get_start_method(allow_none=True) in (None, "fork", "spawn", "forkserver")
    if int(workers) > 1 and len(jobs) > 1 and own:
        with ProcessPoolExecutor(min(int(workers), len(jobs)), mp_context=multiprocessing.get_context("spawn")) as pool:
            yield from pool.map(fn, jobs)
    else:
        yield from map(fn, jobs)
