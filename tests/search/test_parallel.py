"""The local evaluator: worker processes that hold the dataset, stopped cleanly mid-batch."""

import subprocess
import sys
from pathlib import Path

import pytest
from search_helpers import small_robonaut

from evoskill.fitness import Candidate, Settings
from evoskill.search.parallel import Evaluator, evaluate_guarded

HANG_GUARD_S = 120  # only catches a hang; the batch itself takes seconds


@pytest.fixture(scope="module")
def dataset():
    return small_robonaut()


def candidates() -> list[Candidate]:
    subsets = [("SF",), ("SM",), ("T",), ("SF", "SM"), ("SM", "T"), ("SF", "T"), ("SF", "SM", "T"), ("AF", "T")]
    return [Candidate(groups, n_states=3, topology="ergodic") for groups in subsets]


def test_two_workers_return_the_in_process_scores_in_order(dataset):
    settings = Settings()
    with Evaluator(dataset, settings, workers=2) as evaluator:
        pooled = evaluator.map(candidates())
    expected = [evaluate_guarded(c, dataset, settings) for c in candidates()]
    assert [s.candidate for s in pooled] == candidates()
    assert [(s.fitness, s.metrics, s.failure) for s in pooled] == [(s.fitness, s.metrics, s.failure) for s in expected]


CUT_SHORT = """
import sys
sys.path.insert(0, sys.argv[1])
from search_helpers import small_robonaut
from evoskill.fitness import Candidate, Settings
from evoskill.search.parallel import Evaluator

class Interrupt(BaseException):
    pass

def interrupt(done, total, score):
    raise Interrupt

candidates = [Candidate(g, n_states=3, topology="ergodic") for g in [("SF",), ("SM",), ("T",), ("AF",)] * 2]
evaluator = Evaluator(small_robonaut(), Settings(), workers=2)
try:
    with evaluator:
        evaluator.map(candidates, progress=interrupt)
except Interrupt:
    print("interrupted", evaluator._pool)
"""


def test_a_batch_cut_short_stops_its_workers_and_the_process_exits():
    """As on Ctrl-C: an exception after the first score, with the rest still queued."""
    tests = Path(__file__).resolve().parents[1]
    done = subprocess.run([sys.executable, "-c", CUT_SHORT, str(tests)], capture_output=True, text=True,
                          timeout=HANG_GUARD_S)
    assert done.returncode == 0 and done.stdout == "interrupted None\n", done.stderr
    assert "Traceback" not in done.stderr and "Exception" not in done.stderr, done.stderr


STOPPED_WHILE_WORKERS_START = """
import os, signal, sys
sys.path.insert(0, sys.argv[1])
from search_helpers import small_robonaut
from evoskill.fitness import Candidate, Settings
from evoskill.search.parallel import Evaluator
from evoskill.search.signals import Stopped, StopSignals

candidates = [Candidate(g, n_states=3, topology="ergodic") for g in [("SF",), ("SM",), ("T",), ("AF",)] * 2]
try:
    with StopSignals() as signals, Evaluator(small_robonaut(), Settings(), workers=2, stop=signals) as evaluator:
        os.kill(os.getpid(), signal.SIGTERM)  # the workers are still starting
        evaluator.map(candidates)
except Stopped as stop:
    print("stopped", stop, evaluator._pool)
"""


def test_a_stop_signal_while_the_workers_start_stops_the_batch_and_the_process_exits():
    """A stop raised from the signal handler inside loky's start-up once cut a worker's pickle
    short and left the other waiting forever; the stop now comes from the evaluator's own wait."""
    tests = Path(__file__).resolve().parents[1]
    done = subprocess.run([sys.executable, "-c", STOPPED_WHILE_WORKERS_START, str(tests)], capture_output=True,
                          text=True, timeout=HANG_GUARD_S)
    assert done.returncode == 0 and done.stdout == "stopped SIGTERM None\n", done.stderr
    assert "Traceback" not in done.stderr, done.stderr
