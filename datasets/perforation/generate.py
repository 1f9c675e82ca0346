"""Write the simulated perforation store for a size (smoke / default / paper): demonstrations that
end in a perforation (``D###``) and event-free demonstrations (``E###``: light presses and a firm
one that stops before the tear), which measure false alarms on traces that never perforate."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from datasets.perforation.physics import FilmPopulation
from datasets.perforation.schema import PERFORATION_SCHEMA
from datasets.perforation.simulator import BenchParams, DemonstrationOperator, ExploratoryStyle, run_session
from datasets.progress import bar_disabled
from datasets.seeding import indexed_seed
from datasets.store.writer import StoreWriter

log = logging.getLogger(__name__)


def demonstration_seed(base_seed: int, index: int) -> int:
    """Seed of one demonstration, independent of how many others are drawn."""
    return indexed_seed(base_seed, (7919, index + 1))


def event_free_seed(base_seed: int, index: int) -> int:
    """Seed of one event-free demonstration (its own stream: adding them leaves the others unchanged)."""
    return indexed_seed(base_seed, (7927, index + 1))


def simulate_demonstration(seed: int, n_pushes: int, population: FilmPopulation | None = None, bench: BenchParams | None = None,
                           perforate: bool = True, style: ExploratoryStyle | None = None):
    """One demonstration: (channels, meta). With ``perforate`` it must tear the film (meta: the true
    perforation index and force); without, it is recorded as it happened: event-free (``perforated``
    false, f_p None, perforation_index = its sample count) unless the firm press tore the film anyway.

    Simulator ground truth in meta (never a model input): ``exploratory_peak_over_f_p``, the largest
    true force of the pushes before the perforating one over f_p (> 0.2: an exploratory push reached
    level 1); for an event-free one ``peak_over_f_tear``, its largest true force over the force its
    film would tear at."""
    rng = np.random.default_rng(seed)
    film = (population or FilmPopulation()).draw(rng)
    operator = DemonstrationOperator(rng, n_pushes, film, style=style, perforate=perforate)
    result = run_session(operator, film, rng, bench)
    arrays = result.arrays
    meta = {"stiffness_scale": film.stiffness_scale, "x_perforation_mm": film.x_perforation_mm, "thickness_um": film.thickness_um,
            "n_pushes": n_pushes, "seed": seed, "duration_s": float(arrays["time"][-1]), "perforation_source": "simulator"}
    if result.perforation_index is None:
        if perforate:
            raise RuntimeError(f"demonstration with seed {seed} did not perforate the film")
        f_tear = film.static_force(film.x_perforation_mm)
        meta.update({"perforated": False, "f_p": None, "perforation_index": len(arrays["force"]),
                     "peak_over_f_tear": float(arrays["force_true"].max() / f_tear)})
        return arrays, meta
    if not perforate:
        log.warning("event-free demonstration with seed %d tore its film: recorded as perforated", seed)
    n, f_p = int(result.perforation_index), float(result.f_perforation)
    t_push = operator.exploratory_end_t
    before = arrays["force_true"][: min(n, int(np.searchsorted(arrays["time"], t_push)))]
    meta.update({"perforated": True, "f_p": f_p, "perforation_index": n,
                 "exploratory_peak_over_f_p": float(before.max() / f_p) if len(before) else 0.0})
    return arrays, meta


def simulate_store(path: str | Path, n_demonstrations: int, n_pushes: int, seed: int = 0, operator: str = "O1", progress: bool | None = None,
                   population: FilmPopulation | None = None, bench: BenchParams | None = None, n_event_free: int = 0) -> Path:
    """Simulate ``n_demonstrations`` perforating and ``n_event_free`` event-free demonstrations of one operator into a store."""
    bench = bench or BenchParams()
    plan = [(f"D{i:03d}", i, demonstration_seed(seed, i), True) for i in range(n_demonstrations)]
    plan += [(f"E{i:03d}", n_demonstrations + i, event_free_seed(seed, i), False) for i in range(n_event_free)]
    with StoreWriter(path, PERFORATION_SCHEMA) as writer:
        for rid, index, s, perforate in tqdm(plan, desc="simulate perforation demonstrations", disable=bar_disabled(progress)):
            arrays, meta = simulate_demonstration(s, n_pushes, population, bench, perforate=perforate)
            meta.update({"demonstration": index, "operator": operator, "sample_rate_hz": bench.sample_rate_hz, "source": "simulator"})
            writer.add(rid, arrays, meta, rates={k: bench.sample_rate_hz for k in arrays})
    return Path(path)


def simulate_from_config(cfg: DictConfig, progress: bool | None = None) -> Path:
    """Write the simulated demonstrations of ``cfg.size`` to ``cfg.dataset.store``."""
    size = cfg.dataset.sizes[cfg.size]
    sim = cfg.dataset.simulate
    population = FilmPopulation(**OmegaConf.to_container(sim.film, resolve=True))
    return simulate_store(cfg.dataset.store, int(size.demonstrations), int(size.pushes), seed=int(sim.seed), operator=str(sim.operator),
                          progress=progress, population=population, n_event_free=int(size.get("event_free", 0)))
