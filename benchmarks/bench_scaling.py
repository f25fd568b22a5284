"""The cost of one evaluation (``evoskill.fitness.evaluate``) as the data grows.

Samples: 9 recordings of the simulated Robonaut data (1x), 36 recordings (4x), 36 recordings
of 4x the duration (16x), candidate SF+SM+T (25 channels). Channels: the 9 recordings with
the channels per group scaled so that SF+SM+T hold 25, 76 and 150 channels. Then the
surgical-scale preset (38 recordings, about 40k samples, 76 channels in 16 groups) on SF+SM+T
and on all 16 groups. Every candidate: 6 states, symmetric topology, default settings; the time
is the best of --repeat runs. Growth is "at most linear" when the cost per sample (per sample
and channel) does not rise by more than 25 % from the smallest size to the largest.

    python benchmarks/bench_scaling.py [--repeat 2] [--quick]
"""

from __future__ import annotations

import argparse
import sys
import time

from evoskill.data.simulate import SURGICAL, Scale, robonaut_dataset
from evoskill.fitness import Candidate, Settings, evaluate

INFORMATIVE = ("SF", "SM", "T")
TOLERANCE = 1.25
SAMPLE_SIZES = {"1x": Scale(recordings=9), "4x": Scale(recordings=36), "16x": Scale(recordings=36, duration=4.0)}
CHANNEL_SIZES = {25: 1.0, 76: 3.04, 150: 6.0}  # channels of SF+SM+T -> channels scale


def cost(dataset, groups, repeat: int) -> tuple[float, int, int]:
    """Best time of ``repeat`` evaluations, samples, channels."""
    candidate = Candidate(tuple(groups), 6, "symmetric")
    times = []
    for _ in range(repeat):
        score = evaluate(candidate, dataset, Settings())
        if not score.ok:
            raise SystemExit(f"{candidate.key()} failed: {score.failure}")
        times.append(score.seconds)
    return min(times), int(dataset.lengths.sum()), len(dataset.columns(groups))


def report(title: str, rows: list[tuple[str, float, int, int]], per_channel: bool) -> None:
    print(f"\n{title}")
    print(f"{'size':>6} {'samples':>8} {'channels':>8} {'seconds':>8} {'us/sample':>10} {'us/sample/ch':>12}")
    for name, seconds, samples, channels in rows:
        print(f"{name:>6} {samples:>8} {channels:>8} {seconds:>8.2f} {1e6 * seconds / samples:>10.1f} "
              f"{1e6 * seconds / samples / channels:>12.2f}")
    unit = [s / n / (c if per_channel else 1) for _, s, n, c in rows]
    ratio = unit[-1] / unit[0]
    verdict = "at most linear" if ratio <= TOLERANCE else "faster than linear"
    print(f"cost per sample{' and channel' if per_channel else ''}: x{ratio:.2f} from the smallest to the largest: {verdict}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=2, help="evaluations per size; the best counts (default 2)")
    parser.add_argument("--quick", action="store_true", help="only 1x and 4x samples, 25 and 76 channels, no preset")
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error("--repeat must be at least 1")
    samples = dict(list(SAMPLE_SIZES.items())[:2]) if args.quick else SAMPLE_SIZES
    channels = dict(list(CHANNEL_SIZES.items())[:2]) if args.quick else CHANNEL_SIZES

    rows = []
    for name, scale in samples.items():
        rows.append((name, *cost(robonaut_dataset(0, scale), INFORMATIVE, args.repeat)))
    report("samples (SF+SM+T)", rows, per_channel=False)

    rows = []
    for target, factor in channels.items():
        rows.append((str(target), *cost(robonaut_dataset(0, Scale(recordings=9, channels=factor)), INFORMATIVE, args.repeat)))
    report("channels (9 recordings)", rows, per_channel=True)

    if not args.quick:
        start = time.perf_counter()
        surgical = robonaut_dataset(0, SURGICAL)
        print(f"\nsurgical preset: {surgical!r}, {int(surgical.lengths.sum())} samples, "
              f"generated in {time.perf_counter() - start:.1f} s")
        for groups in (INFORMATIVE, surgical.group_names):
            seconds, n, c = cost(surgical, groups, args.repeat)
            print(f"  {'+'.join(groups) if len(groups) < 5 else f'all {len(groups)} groups'}: {c} channels, "
                  f"{seconds:.2f} s per evaluation, {1e6 * seconds / n:.1f} us per sample")
    return 0


if __name__ == "__main__":
    sys.exit(main())
