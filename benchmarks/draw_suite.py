"""Draw a held-out task suite: random task specs over the ranges the tool is judged on.

`suite.toml` is the development suite: its 33 tasks have been looked at, one by one, for many
scorer changes. A scorer that only wins there is tuned to it. This draws fresh tasks from a
seed over the ranges a real recording set may have (2-16 groups, 2-40 recordings, 2-10 true
states, repeated, mirrored and branching structure, redundant and mirror-image sensors, every
distractor kind, few long recordings or many short ones) and writes them as a suite file that
`bench_science.py --suite` runs:

    python benchmarks/draw_suite.py --seed 1 --tasks 30 --out heldout-1.toml
    python benchmarks/bench_science.py --suite heldout-1.toml --out heldout-1.json

Every spec is checked by `evoskill.data.tasks.TaskSpec.check`. A task holds at most
``MAX_TOTAL_SAMPLES`` samples, the size of the development suite's largest tasks, so that a
suite runs in about the time of the development one.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from evoskill.data.tasks import DISTRACTOR_KINDS, TaskSpec

SHAPES = {"chain": 0.25, "cycle": 0.3, "mirrored": 0.3, "branching": 0.15}
RECORDINGS = (2, 2, 3, 3, 4, 6, 8, 10, 15, 20, 30, 40)  # few long recordings are common
CHANNELS = ((1, 3), (2, 4), (3, 6), (4, 12))
LOOPS = ((1, 3), (2, 4), (3, 6))
NOISE = (0.8, 1.0, 1.3)
MAX_TOTAL_SAMPLES = 16_000
MIN_SAMPLES_PER_SEGMENT = 15


def draw_spec(rng: np.random.Generator, name: str) -> TaskSpec:
    """One random task spec (redrawn until it is valid and within the sample budget)."""
    while True:
        shape = str(rng.choice(list(SHAPES), p=list(SHAPES.values())))
        states = int(rng.integers(3 if shape == "branching" else 2, 11))
        recordings = int(rng.choice(RECORDINGS))
        loops = tuple(int(v) for v in LOOPS[rng.integers(len(LOOPS))])
        informative = int(rng.choice((1, 1, 2, 2, 3)))
        redundant = int(rng.integers(0, informative + 1)) if rng.random() < 0.4 else 0
        groups = int(rng.integers(max(2, informative + redundant), 17))
        distractors = tuple(str(k) for k in rng.choice(DISTRACTOR_KINDS, size=groups - informative - redundant))
        locations = 1
        if "offset" in distractors and recordings >= 6 and rng.random() < 0.3:
            locations = int(rng.integers(2, 4))
        spec = TaskSpec(
            name=name, shape=shape, states=states, recordings=recordings, loops=loops,
            informative=informative,
            one_group_suffices=bool(informative < 2 or rng.random() < 0.7 or states < 3),
            redundant=redundant, mirror=bool(redundant and rng.random() < 0.5),
            distractors=distractors, channels=CHANNELS[rng.integers(len(CHANNELS))],
            noise=float(rng.choice(NOISE)), locations=locations,
        )
        low = max(300, MIN_SAMPLES_PER_SEGMENT * spec.max_segments())
        high = min(5000, MAX_TOTAL_SAMPLES // recordings)
        if low > high:
            continue
        samples = int(round(np.exp(rng.uniform(np.log(low), np.log(high))), -1))
        spec = replace(spec, samples=min(max(samples, low), high))
        return spec.check()


def to_toml(spec: TaskSpec, seed: int) -> str:
    defaults = TaskSpec()
    lines = ["[[task]]", f'name = "{spec.name}"', f"seed = {seed}"]
    for key, value in asdict(spec).items():
        if key == "name" or value == getattr(defaults, key):
            continue
        if isinstance(value, bool):
            text = "true" if value else "false"
        elif isinstance(value, str):
            text = f'"{value}"'
        elif isinstance(value, tuple):
            text = "[" + ", ".join(f'"{v}"' if isinstance(v, str) else str(v) for v in value) + "]"
        else:
            text = repr(value)
        lines.append(f"{key} = {text}")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, required=True, help="draws the suite (tasks get seeds from it)")
    parser.add_argument("--tasks", type=int, default=30, help="number of tasks (default 30)")
    parser.add_argument("--out", required=True, help="suite file to write")
    args = parser.parse_args(argv)
    if args.tasks < 1:
        parser.error("--tasks must be at least 1")
    rng = np.random.default_rng(args.seed)
    blocks = [f"# Held-out suite drawn by benchmarks/draw_suite.py --seed {args.seed} --tasks {args.tasks}\n"]
    for index in range(1, args.tasks + 1):
        spec = draw_spec(rng, f"s{args.seed}-t{index:02d}")
        shape = f"{spec.shape}-k{spec.states}"
        spec = replace(spec, name=f"{spec.name}-{shape}")
        blocks.append(to_toml(spec, int(rng.integers(1, 2**31))))
    try:
        Path(args.out).write_text("\n".join(blocks))
    except OSError as error:
        parser.error(f"cannot write --out {args.out}: {error}")
    print(f"wrote {args.tasks} tasks to {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
