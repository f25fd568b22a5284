import re
import shutil
from dataclasses import asdict
import subprocess
from pathlib import Path

import numpy as np
import pytest

from evoskill.cli import main
from evoskill.errors import EvoskillError
from evoskill.fitness import Candidate, Score
from evoskill.report import write_report
from evoskill.search.fidelity import Evaluation
from evoskill.search.run import RunState
from evoskill.search.store import GENERATION_COLUMNS, METRICS, RunFolder, sha256_file

CHROMIUM = shutil.which("chromium")
SEARCH = """
name = "wiping-report"
dataset = "{dataset}"
seed = 0
[search]
algorithm = "{algorithm}"
population = 4
generations = 2
[genome]
states = [2, 4]
topologies = ["ergodic"]
"""


def fake_run(root: Path, wiping_path: Path, automaton, algorithm: str) -> Path:
    """A run folder written through RunFolder, with made-up scores around the real automaton."""
    search_file = root / f"{algorithm}.toml"
    search_file.write_text(SEARCH.format(dataset=wiping_path, algorithm=algorithm))
    info = {"name": "wiping-report", "dataset": str(wiping_path), "groups": ["force", "angvel", "position"], "overrides": {}}
    folder = RunFolder.create(root / f"run-{algorithm}", search_file, info)
    best = Score(automaton.candidate, automaton.fitness, automaton.metrics, 3, automaton.n_clusters, 0.8)
    others = [
        Score(Candidate(("position",), 2, "ergodic"), 0.05, {m: 0.2 for m in METRICS}, 2, 4, 0.5),
        Score(Candidate(("angvel",), 4, "ergodic"), 0.0, {}, None, None, 0.1, "degenerate: one state"),
        Score(Candidate(("force",), 3, "ergodic"), 0.08, {m: 0.9 if m == "symmetry" else 0.3 for m in METRICS}, 3, 5, 0.6),
    ]
    folder.append_evaluations(1, [Evaluation(s) for s in others])
    extent = folder.append_evaluations(2, [Evaluation(best), Evaluation(others[0])])
    log = [
        dict(zip(GENERATION_COLUMNS, (1, 3, 0, 0.08, 0.043, 0.9, 2.0, others[2].candidate.key()))),
        dict(zip(GENERATION_COLUMNS, (2, 1, 1, best.fitness, 0.09, 0.7, 1.0, best.candidate.key()))),
    ]
    folder.write_generations(log)
    folder.checkpoints.save(asdict(RunState(
        sha256_file(folder.search_file), 2, [], {}, {}, log, {"key": best.candidate.key(), "fitness": best.fitness},
        0, 3.0, extent, "generations",
    )))
    if algorithm == "nsga2":
        folder.write_pareto([(2, Evaluation(best)), (1, Evaluation(others[2]))])
    automaton.save(folder.best_dir / "automaton.json")
    return folder.path


@pytest.fixture(scope="module")
def nsga2_report(wiping_path, wiping_automaton, tmp_path_factory) -> Path:
    run = fake_run(tmp_path_factory.mktemp("report"), wiping_path, wiping_automaton, "nsga2")
    return write_report(run)


def test_the_report_holds_every_section_with_embedded_figures(nsga2_report, wiping_automaton):
    page = nsga2_report.read_text()
    assert nsga2_report.name == "report.html"
    for heading in ["Automaton", "Graph", "Why these groups?", "Transition matrix", "QS sequences",
                    "Fitness over generations", "Pareto front", "Davies-Bouldin curve", "Top candidates"]:
        assert f"<h2>{heading}</h2>" in page
    sources = re.findall(r'<img alt="[^"]*" src="([^"]*)"', page)
    assert all(s.startswith(("data:image/png;base64,", "data:image/svg+xml;base64,")) for s in sources)
    # graph, group gains, state curve, transition matrix, QS diagrams, fitness, Pareto front, Davies-Bouldin
    assert len(sources) == 1 + 2 + 1 + len(wiping_automaton.sequences) + 1 + 1 + 1
    assert "http://" not in page.replace("http://www.w3.org", "") and "src=\"file:" not in page
    # the top candidates: scored ones only, best first
    table = page[page.index("<h2>Top candidates</h2>"):]
    assert table.index(wiping_automaton.candidate.key()) < table.index("force|states=3") < table.index("position|")
    assert "angvel|states=4" not in table


def test_the_why_section_shows_the_explanation(nsga2_report, wiping_automaton):
    why = nsga2_report.read_text().split("<h2>Why these groups?</h2>")[1].split("<h2>")[0]
    weights = RunFolder(nsga2_report.parent).spec().settings().weights
    for metric in wiping_automaton.metrics:  # a metric reported but not weighted (symmetry) costs nothing
        assert (f"<td>{metric}</td>" in why) == (weights.get(metric, 0) > 0), metric
    for group in ("force", "angvel", "position"):
        assert f"<td>{group}</td>" in why
    # the fake run's neighbours of force+angvel: force alone (one group less) among them
    assert "force|states=3|topology=ergodic" in why and "-angvel" in why
    assert 'alt="group gains"' in why and 'alt="state-count curve"' in why


def test_a_ga_run_has_no_pareto_section(wiping_path, wiping_automaton, tmp_path, capsys):
    run = fake_run(tmp_path, wiping_path, wiping_automaton, "ga")
    assert main(["report", str(run), "-o", str(tmp_path / "page.html")]) == 0
    assert "page.html" in capsys.readouterr().out
    page = (tmp_path / "page.html").read_text()
    assert "<h2>Pareto front</h2>" not in page and "<h2>QS sequences</h2>" in page


def test_a_run_without_an_exported_automaton_says_how_to_make_one(wiping_path, wiping_automaton, tmp_path):
    run = fake_run(tmp_path, wiping_path, wiping_automaton, "ga")
    (run / "best" / "automaton.json").unlink()
    with pytest.raises(EvoskillError, match=r"automaton.json does not exist; write it with `evoskill export"):
        write_report(run)


def chromium_state(page: Path, profile: Path) -> tuple[str, str]:
    """(data-figures, data-figure-count) of <body> after headless Chromium loaded the page."""
    result = subprocess.run(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         f"--user-data-dir={profile}", "--virtual-time-budget=10000", "--dump-dom", page.resolve().as_uri()],
        capture_output=True, text=True, timeout=300,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    body = re.search(r"<body([^>]*)>", result.stdout)
    assert body, result.stdout[:500]
    figures = re.search(r'data-figures="(\w+)"', body.group(1))
    count = re.search(r'data-figure-count="(\d+)"', body.group(1))
    return (figures.group(1) if figures else "", count.group(1) if count else "")


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (CI installs Debian's chromium package)")
def test_without_graphviz_the_graph_is_drawn_by_matplotlib_and_loads_in_chromium(
        wiping_path, wiping_automaton, tmp_path, monkeypatch):
    run = fake_run(tmp_path, wiping_path, wiping_automaton, "ga")
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))  # no dot
    assert shutil.which("dot") is None
    page = write_report(run).read_text()
    graph = page.split("<h2>Graph</h2>")[1].split("</section>")[0]
    assert '<img alt="automaton graph" src="data:image/png;base64,' in graph and "<pre>" not in graph
    assert chromium_state(run / "report.html", tmp_path / "profile") == ("loaded", str(page.count("<img ")))


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (CI installs Debian's chromium package)")
def test_every_figure_loads_in_headless_chromium(nsga2_report, tmp_path):
    page = nsga2_report.read_text()
    n_images = page.count("<img ")
    assert chromium_state(nsga2_report, tmp_path / "profile") == ("loaded", str(n_images))
    # The check itself notices a broken figure.
    broken = tmp_path / "broken.html"
    broken.write_text(page.replace("data:image/png;base64,", "data:image/png;base64,AAAA", 1))
    assert chromium_state(broken, tmp_path / "profile")[0] == "broken"


def test_the_davies_bouldin_curve_has_a_log_scale(monkeypatch):
    from evoskill.report import figures

    monkeypatch.setattr(figures, "_png", lambda fig: fig.axes[0].get_yscale())
    assert figures.davies_bouldin_curve(np.arange(2, 6), np.array([0.4, 3.0, 900.0, 17000.0]), 3) == "log"
