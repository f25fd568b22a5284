"""Recount the qualitative states of a suite run's picks with this tree's transit rule.

A change to ``evoskill.fitness.transits`` leaves every fitness, and so every search, as it
was: only the count of qualitative states (fitted states less transits) that
``bench_science.py`` reports changes. This script refits each task's chosen candidate of a
``bench_science.py --out`` JSON (same seed, so the same fit), recounts its transits, and prints
the state errors beside the stored ones.

    python benchmarks/recount_states.py benchmarks/results/science-0.13.0-seed0.json [...]
"""

from __future__ import annotations

import argparse
import json
import warnings
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from bench_science import SUITE
from evoskill.data.tasks import load_suite, make_task
from evoskill.fitness import Candidate, Settings, min_dwell_samples, segment, state_moments, transits
from evoskill.qs import split


def candidate_of(key):
    """The Candidate of its key (``Candidate.key``)."""
    groups, *fields = key.split("|")
    values = dict(field.split("=", 1) for field in fields)
    threshold, mode = values.pop("drop").split("/")
    states = values.pop("states")
    return Candidate(tuple(groups.split("+")), n_states=states if states == "auto" else int(states),
                     topology=values.pop("topology"), drop_threshold=float(threshold),
                     drop_mode=mode, **values)


def recount(job):
    """(task, fitted states, transits, state error) of one stored pick."""
    name, key, true_states, seed = job
    warnings.simplefilter("ignore")
    dataset, _ = make_task(*load_suite(SUITE)[name])
    settings = Settings(seed=seed)
    seg = segment(candidate_of(key), dataset, settings)
    passing = transits(split(seg.states, seg.features.lengths), *state_moments(seg.model),
                       min_dwell_samples(dataset, settings))
    return name, seg.model.n_states, len(passing), seg.model.n_states - len(passing) - true_states


def summary(errors):
    errors = np.asarray(errors)
    return (f"within +-1 {np.mean(np.abs(errors) <= 1):.0%}, exact {np.sum(errors == 0)}, "
            f"under / over by more than 1: {np.sum(errors < -1)} / {np.sum(errors > 1)}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="bench_science.py JSON files")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    for path in args.runs:
        with open(path) as file:
            run = json.load(file)
        picked = [t for t in run["tasks"] if t.get("chosen")]
        jobs = [(t["task"], t["chosen"], t["true_states"], run["options"]["seed"]) for t in picked]
        with ProcessPoolExecutor(args.workers) as pool:
            results = list(pool.map(recount, jobs))
        stored = [t["state_error"] for t in picked]
        print(f"{path}: now {summary([r[3] for r in results])}; stored {summary(stored)}")
        for (name, fitted, passing, error), before in zip(results, stored):
            if error != before:
                print(f"    {name}: state error {before:+d} -> {error:+d} ({fitted} fitted, "
                      f"{passing} transits)")


if __name__ == "__main__":
    main()
