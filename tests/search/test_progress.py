"""The progress display of run, resume and landscape (evoskill.search.progress)."""

import io
import time
from types import SimpleNamespace

import pytest
from search_helpers import write_search

from evoskill.cli import main
from evoskill.fitness import DEFAULT_WEIGHTS, Score
from evoskill.search import parallel, progress
from evoskill.search.progress import Console, Progress


class FakeClock:
    def __init__(self):
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


@pytest.fixture
def clock(monkeypatch) -> FakeClock:
    fake = FakeClock()
    monkeypatch.setattr(progress.time, "monotonic", fake)
    return fake


def test_the_eta_covers_the_whole_job_at_this_sessions_rate(clock):
    display = Progress(io.StringIO(), interval=60)
    display.plan(done=20, planned=120)  # 20 done by an earlier session
    clock.now += 10
    display.evaluated(30)  # 10 in 10 s: 1 per second, 90 to go
    assert display.text() == "30/120 evaluations, 1.00/s, best -, ETA 1:30"
    display.close()


def test_the_time_limit_caps_the_eta(clock):
    display = Progress(io.StringIO(), interval=60)
    display.plan(done=0, planned=100, best=0.5, time_left=40.0)
    clock.now += 10
    display.evaluated(10, Score(None, 0.75, {}, 3, 3, 1.0))
    assert display.text() == "10/100 evaluations, 1.00/s, best 0.7500, ETA 0:30 (time limit)"
    display.close()


def test_a_run_plans_generations_times_population_less_the_cache_hits():
    console = Console(err=io.StringIO())
    console.progress.interval = 60
    options = SimpleNamespace(population=10, generations=5, time_limit=None)
    log = [{"evaluations": 10, "cache_hits": 0}, {"evaluations": 6, "cache_hits": 4}]
    state = SimpleNamespace(log=log, generation=2, elapsed=12.0, best={"fitness": 0.4})
    console.generation_started(state, options, new=6)  # 4 hits again: 8 of 30 members were hits
    # 16 done, 6 now, 2 generations to come at 10 x (1 - 8 / 30) each: 14.7
    assert (console.progress.done, console.progress.planned, console.progress.best) == (16, 37, 0.4)
    console.evaluated(2, 6)
    assert console.progress.done == 18
    console.generation_started(state, options, new=6, sweep=5)  # the final sweep's candidates come on top
    assert console.progress.planned == 42
    console.close()


def test_the_final_sweep_plans_its_candidates_and_reports_its_line():
    out = io.StringIO()
    console = Console(out=out, err=io.StringIO())
    console.progress.interval = 60
    state = SimpleNamespace(log=[{"evaluations": 10, "cache_hits": 0}], best={"fitness": 0.4, "key": "A|states=3"})
    console.sweep_started(state, 3)  # the forward selection's first round
    assert (console.progress.done, console.progress.planned) == (10, 13)
    console.sweep_started(state, 4, done=3)  # the state counts and topologies
    assert (console.progress.done, console.progress.planned) == (13, 17)
    state.sweep = {"evaluations": 7, "cache_hits": 2, "forward_evaluations": 3, "seconds": 1.5}
    state.best = {"fitness": 0.5, "key": "A|states=4"}
    console.sweep_finished(state)
    assert ("sweep    evaluations   7 (cache hits   2, forward selection 3)  best 0.5000  1.5 s  A|states=4"
            in out.getvalue())
    console.close()


def test_on_a_terminal_it_is_a_tqdm_bar():
    class Terminal(io.StringIO):
        def isatty(self):
            return True

    err = Terminal()
    with Progress(err) as display:
        display.plan(0, 8)
        display.evaluated(4)
    assert "50%|" in err.getvalue() and "4/8 evaluations" in err.getvalue()


def test_off_a_terminal_lines_appear_while_a_slow_evaluation_runs(tmp_path, monkeypatch, capsys):
    """Each fake evaluation waits until a progress line has been printed (or gives up)."""
    monkeypatch.setattr(progress, "LINE_INTERVAL_S", 0.05)
    seen = []

    def slow(candidate, dataset, settings):
        printed = ""
        deadline = time.monotonic() + 30
        while "progress: " not in printed and time.monotonic() < deadline:
            time.sleep(0.02)
            printed = capsys.readouterr().err
        seen.append(printed)
        return Score(candidate, 0.5, dict.fromkeys(DEFAULT_WEIGHTS, 0.5), 3, 3, 0.0)

    monkeypatch.setattr(parallel, "evaluate", slow)
    search = write_search(tmp_path, population=3, generations=1)
    monkeypatch.setattr("evoskill.cli.search._export_at_end", lambda folder, console: None)
    assert main(["run", str(search), "--out", str(tmp_path / "run")]) == 0
    assert seen and all("progress: " in printed for printed in seen)
    assert all("evaluations" in printed and "ETA" in printed for printed in seen)


def test_quiet_prints_no_progress(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(progress, "LINE_INTERVAL_S", 0.01)

    def slow(candidate, dataset, settings):
        time.sleep(0.1)
        return Score(candidate, 0.5, dict.fromkeys(DEFAULT_WEIGHTS, 0.5), 3, 3, 0.0)

    monkeypatch.setattr(parallel, "evaluate", slow)
    monkeypatch.setattr("evoskill.cli.search._export_at_end", lambda folder, console: None)
    search = write_search(tmp_path, population=3, generations=1)
    assert main(["run", str(search), "--out", str(tmp_path / "run"), "--quiet"]) == 0
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err == ""
