"""Write the simulated perforation store (demonstrations) for a size (smoke / default / paper)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from datasets.perforation.physics import FilmPopulation
from datasets.perforation.schema import PERFORATION_SCHEMA
from datasets.perforation.simulator import BenchParams, DemonstrationOperator, run_session
from datasets.seeding import indexed_seed
from datasets.store.writer import StoreWriter


def demonstration_seed(base_seed: int, index: int) -> int:
    """Seed of one demonstration, independent of how many others are drawn."""
    return indexed_seed(base_seed, (7919, index + 1))


def simulate_demonstration(seed: int, n_pushes: int, population: FilmPopulation | None = None, bench: BenchParams | None = None):
    """One demonstration: (channels, meta) with the true perforation instant and force."""
    rng = np.random.default_rng(seed)
    film = (population or FilmPopulation()).draw(rng)
    result = run_session(DemonstrationOperator(rng, n_pushes, film), film, rng, bench)
    if result.perforation_index is None:
        raise RuntimeError(f"demonstration with seed {seed} did not perforate the film")
    meta = {
        "f_p": float(result.f_perforation),
        "perforation_index": int(result.perforation_index),
        "perforation_source": "simulator",
        "stiffness_scale": film.stiffness_scale,
        "x_perforation_mm": film.x_perforation_mm,
        "thickness_um": film.thickness_um,
        "n_pushes": n_pushes,
        "seed": seed,
        "duration_s": float(result.arrays["time"][-1]),
    }
    return result.arrays, meta


def simulate_store(path: str | Path, n_demonstrations: int, n_pushes: int, seed: int = 0, operator: str = "O1", progress: bool = True,
                   population: FilmPopulation | None = None, bench: BenchParams | None = None) -> Path:
    """Simulate ``n_demonstrations`` demonstrations of one operator into a store."""
    bench = bench or BenchParams()
    with StoreWriter(path, PERFORATION_SCHEMA) as writer:
        for i in tqdm(range(n_demonstrations), desc="simulate perforation demonstrations", disable=not progress):
            s = demonstration_seed(seed, i)
            arrays, meta = simulate_demonstration(s, n_pushes, population, bench)
            meta.update({"demonstration": i, "operator": operator, "sample_rate_hz": bench.sample_rate_hz, "source": "simulator"})
            writer.add(f"D{i:03d}", arrays, meta, rates={k: bench.sample_rate_hz for k in arrays})
    return Path(path)


def simulate_from_config(cfg: DictConfig, progress: bool = True) -> Path:
    """Write the simulated demonstrations of ``cfg.size`` to ``cfg.dataset.store``."""
    size = cfg.dataset.sizes[cfg.size]
    sim = cfg.dataset.simulate
    population = FilmPopulation(**OmegaConf.to_container(sim.film, resolve=True))
    return simulate_store(cfg.dataset.store, int(size.demonstrations), int(size.pushes), seed=int(sim.seed), operator=str(sim.operator),
                          progress=progress, population=population)
