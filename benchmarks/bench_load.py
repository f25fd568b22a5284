"""Reading dataset folders: evoskill's load_dataset against bare pandas.read_csv of the same files.

Workload of the foundation issue: 45 recordings x 600 samples x 110 channels (one CSV each,
values at sensor resolution 1e-4), plus the simulated Robonaut folder (arm and hand streams,
polyphase alignment). Prints best-of-N times and the ratio (load_dataset / bare read).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
import tomli_w

from evoskill.data import load_dataset
from evoskill.data.simulate import write_robonaut


def write_flat_folder(root: Path, n_recordings=45, n_samples=600, n_channels=110) -> Path:
    rng = np.random.default_rng(0)
    columns = [f"c{i:03d}" for i in range(n_channels)]
    entries = []
    for i in range(n_recordings):
        values = np.round(np.cumsum(rng.normal(size=(n_samples, n_channels)), axis=0), 4)
        frame = pd.DataFrame(values, columns=columns)
        frame.insert(0, "time", np.arange(n_samples) / 10.0)
        frame["label"] = np.arange(n_samples) * 6 // n_samples + 1
        frame.to_csv(root / f"rec{i:02d}.csv", index=False)
        entries.append({"file": f"rec{i:02d}.csv", "location": 1 + i // 5, "repetition": 1 + i % 5})
    groups = {f"g{g}": columns[g * 11 : (g + 1) * 11] for g in range(10)}
    doc = {"name": "flat", "rate_hz": 10.0, "groups": groups, "recordings": entries}
    (root / "dataset.toml").write_text(tomli_w.dumps(doc))
    return root


def best_of(repeats: int, fn) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def compare(name: str, root: Path, repeats: int) -> None:
    files = sorted(root.rglob("*.csv"))
    bare = best_of(repeats, lambda: [pd.read_csv(f) for f in files])
    ours = best_of(repeats, lambda: load_dataset(root))
    size = sum(f.stat().st_size for f in files) / 2**20
    print(f"{name}: {len(files)} files, {size:.1f} MiB")
    print(f"  pandas.read_csv only  {bare:7.3f} s")
    print(f"  evoskill load_dataset {ours:7.3f} s   ratio {ours / bare:5.2f}x (validation, alignment included)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "flat").mkdir()
        compare("45 x 600 x 110 single-stream", write_flat_folder(tmp / "flat"), args.repeats)
        compare("simulated Robonaut (arm 10 Hz + hand 31.25 Hz)", write_robonaut(tmp / "robonaut"), args.repeats)


if __name__ == "__main__":
    main()
