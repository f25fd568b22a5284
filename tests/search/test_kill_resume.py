"""The command as a user runs it, in a subprocess: SIGKILL at random moments, SIGTERM, Ctrl-C."""

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from search_helpers import outcome, write_search

from evoskill.search.store import RunFolder

POLL_S = 0.01
TIMEOUT_S = 600  # a hang guard only: generous, CI machines are shared


def command(*args: str) -> list[str]:
    return [sys.executable, "-m", "evoskill.cli", *args, "--quiet"]


def checkpoint_stamp(run: Path):
    try:
        stat = (run / "checkpoint.json").stat()
    except FileNotFoundError:
        return None
    return stat.st_mtime_ns, stat.st_size, stat.st_ino


def wait_for_checkpoints(process: subprocess.Popen, run: Path, count: int) -> bool:
    """Wait until checkpoint.json has been (re)written ``count`` times; False if the process ended first."""
    seen, stamp, deadline = 0, checkpoint_stamp(run), time.monotonic() + TIMEOUT_S
    while seen < count:
        if process.poll() is not None:
            return False
        assert time.monotonic() < deadline, "the search made no progress"
        time.sleep(POLL_S)
        new = checkpoint_stamp(run)
        if new != stamp:
            seen, stamp = seen + 1, new
    return True


@pytest.fixture(scope="module")
def search(tmp_path_factory) -> Path:
    # Long enough that a run cut after one or two checkpoints cannot finish before the next kill.
    return write_search(tmp_path_factory.mktemp("kill"), generations=14)


@pytest.fixture(scope="module")
def pruning_search(search) -> Path:
    """The same search with multi-fidelity evaluation ([search] prune)."""
    path = search.parent / "prune.toml"
    path.write_text(search.read_text().replace("[search]", "[search]\nprune = true"))
    return path


def run_uninterrupted(search: Path) -> tuple:
    out = search.parent / f"uninterrupted-{search.stem}"
    subprocess.run(command("run", str(search), "--out", str(out), "--workers", "1"), check=True, timeout=TIMEOUT_S)
    return outcome(out)


@pytest.fixture(scope="module")
def uninterrupted(search) -> tuple:
    return run_uninterrupted(search)


@pytest.mark.parametrize("workers, seed, max_kills, prune", [(1, 11, 3, False), (2, 12, 2, False), (2, 13, 2, True)])
def test_killed_and_resumed_runs_end_as_the_uninterrupted_run(request, workers, seed, max_kills, prune):
    search = request.getfixturevalue("pruning_search" if prune else "search")
    uninterrupted = run_uninterrupted(search) if prune else request.getfixturevalue("uninterrupted")
    rng = random.Random(seed)
    out = search.parent / f"killed-{workers}-{search.stem}"
    args = command("run", str(search), "--out", str(out), "--workers", str(workers))
    kills = 0
    while kills < max_kills:
        process = subprocess.Popen(args)
        alive = wait_for_checkpoints(process, out, rng.randint(1, 2))
        if alive:
            time.sleep(rng.uniform(0.0, 0.4))  # usually in the middle of a generation's evaluations
        if process.poll() is None:
            process.kill()
            kills += 1
        process.wait(timeout=TIMEOUT_S)
        args = command("resume", str(out), "--workers", str(workers))
        if process.returncode == 0:
            break
    if kills == max_kills:
        subprocess.run(args, check=True, timeout=TIMEOUT_S)
    assert kills >= 2  # the search really was cut short, more than once
    assert outcome(out) == uninterrupted


def children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (Linux /proc)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:  # ended meanwhile
            continue
        if int(fields[1]) == pid:
            found.append(int(stat.parent.name))
    return found


def running(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads processes from Linux /proc")
def test_the_workers_of_a_killed_run_end_with_it(search, tmp_path):
    out = tmp_path / "killed-workers"
    # stderr: the resource tracker's note on the semaphores it cleans up after the kill
    process = subprocess.Popen(command("run", str(search), "--out", str(out), "--workers", "2"),
                               stderr=subprocess.DEVNULL)
    assert wait_for_checkpoints(process, out, 2)  # a generation evaluated: the workers run
    workers = [pid for pid in children(process.pid)
               if "popen_loky" in Path(f"/proc/{pid}/cmdline").read_text(errors="replace")]
    assert len(workers) == 2
    process.kill()  # as the OOM killer would: no handler runs
    process.wait(timeout=TIMEOUT_S)
    deadline = time.monotonic() + TIMEOUT_S
    while any(running(pid) for pid in workers):
        assert time.monotonic() < deadline, "a worker outlived its run"
        time.sleep(POLL_S)


@pytest.mark.parametrize("workers, signum, to_group", [
    (1, signal.SIGTERM, False), (2, signal.SIGTERM, False), (2, signal.SIGINT, True),  # last: Ctrl-C
])
def test_a_stop_signal_finishes_the_checkpoint_and_says_how_to_resume(search, uninterrupted, workers, signum, to_group):
    out = search.parent / f"stopped-{workers}-{signum.name}"
    process = subprocess.Popen(
        [sys.executable, "-m", "evoskill.cli", "run", str(search), "--out", str(out), "--workers", str(workers)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )
    assert wait_for_checkpoints(process, out, 2)
    assert RunFolder(out).is_running()
    if to_group:  # a terminal's Ctrl-C reaches the workers too
        os.killpg(process.pid, signum)
    else:
        process.send_signal(signum)
    stdout, stderr = process.communicate(timeout=TIMEOUT_S)
    assert process.returncode == 130, stderr
    assert f"stopped by {signum.name}" in stdout and f"evoskill resume {out}" in stdout
    assert "Traceback" not in stderr, stderr
    assert not RunFolder(out).is_running()
    body, note = RunFolder(out).checkpoint()
    assert note is None and body["finished"] is None and 1 <= body["generation"] < 6
    subprocess.run(command("resume", str(out)), check=True, timeout=TIMEOUT_S)
    assert outcome(out) == uninterrupted
