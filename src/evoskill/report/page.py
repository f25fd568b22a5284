"""`evoskill report`: one self-contained HTML page of a run (every image embedded as a data URI).

Sections: the exported automaton's summary, its graph (Graphviz when ``dot`` is installed,
matplotlib otherwise), why these groups (evoskill.report.explain), the transition-matrix heat
map (thesis Fig. 4.11), the QS diagram of every training recording with its reference labels
underneath (Fig. 2.6), fitness over generations, the Pareto front of an NSGA-II run, the
Davies-Bouldin curve of the exported feature set and the top candidates. A small script marks
the page once every image has loaded (``<body data-figures="loaded">``), for headless checks.
"""

from __future__ import annotations

import base64
import html
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd

from evoskill.atomic import write_atomic
from evoskill.automaton import Automaton, dot
from evoskill.cluster import FCM
from evoskill.cluster.validity import validity_curve
from evoskill.report.explain import Explanation, explain
from evoskill.search.store import METRICS, RunFolder, RunFolderError

from . import figures

TOP_CANDIDATES = 10
DB_MAX_SAMPLES = 3000  # the Davies-Bouldin curve clusters an even subsample of the features

STYLE = """
body { font-family: Helvetica, Arial, sans-serif; margin: 2em auto; max-width: 72em; color: #222; }
h1 { font-size: 1.6em; } h2 { font-size: 1.2em; border-bottom: 1px solid #ccc; margin-top: 2em; }
table { border-collapse: collapse; font-size: 0.85em; } td, th { padding: 0.2em 0.6em; border: 1px solid #ddd; }
img { max-width: 100%; display: block; margin: 0.5em 0; } .note { color: #666; font-size: 0.9em; }
section { overflow-x: auto; }
"""
# Sets data-figures on <body> to "loaded" when every image decoded, "broken" otherwise.
CHECK_SCRIPT = """
window.addEventListener("load", function () {
  var images = Array.prototype.slice.call(document.images);
  var ok = images.every(function (i) { return i.complete && i.naturalWidth > 0; });
  document.body.setAttribute("data-figures", ok ? "loaded" : "broken");
  document.body.setAttribute("data-figure-count", String(images.length));
});
"""


def default_output(run: str | os.PathLike) -> Path:
    return Path(run) / "report.html"


def write_report(run: str | os.PathLike, out: str | os.PathLike | None = None,
                 dataset: str | os.PathLike | None = None) -> Path:
    """Render the report of run folder ``run`` to ``out`` (default ``run/report.html``).

    The training dataset (the run's own, or ``dataset``) supplies the reference labels and the
    features of the Davies-Bouldin curve.
    """
    folder = RunFolder(run)
    spec = folder.spec()
    path = folder.best_dir / "automaton.json"
    if not path.exists():
        raise RunFolderError(f"{path} does not exist; write it with `evoskill export {folder.path}`")
    automaton = Automaton.load(path)
    data = folder.dataset(dataset)  # checked against the run's fingerprint
    decoded = automaton.decode(data)
    generations, evaluations = folder.generations(), folder.evaluations()
    sections = [
        ("Automaton", _summary(automaton, spec.name)),
        ("Graph", _graph(automaton)),
        ("Why these groups?", _why(explain(path, data))),
        ("Transition matrix", _img(figures.transition_heatmap(automaton.model.transmat_, _hidden_names(automaton)),
                                   "transition matrix")),
        ("QS sequences", _qs_diagrams(automaton, decoded)),
        ("Fitness over generations", _fitness(generations)),
    ]
    if spec.multi_objective:
        sections.append(("Pareto front", _pareto(folder.pareto(), spec.objectives(), automaton)))
    sections += [
        ("Davies-Bouldin curve", _davies_bouldin(automaton, decoded.features.X)),
        ("Top candidates", _top_candidates(evaluations)),
    ]
    out = default_output(run) if out is None else Path(out)
    write_atomic(out, _page(f"evoskill run {spec.name}", sections))
    return out


def _page(title: str, sections: list[tuple[str, str]]) -> str:
    body = "\n".join(f"<section><h2>{html.escape(h)}</h2>\n{content}</section>" for h, content in sections)
    return (
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>'
        f"<style>{STYLE}</style><script>{CHECK_SCRIPT}</script></head>\n"
        f"<body><h1>{html.escape(title)}</h1>\n{body}\n</body></html>\n"
    )


def _img(data: bytes, alt: str, mime: str = "image/png") -> str:
    encoded = base64.b64encode(data).decode("ascii")
    return f'<img alt="{html.escape(alt)}" src="data:{mime};base64,{encoded}">'


def _note(text: str) -> str:
    return f'<p class="note">{html.escape(text)}</p>'


def _summary(automaton: Automaton, run: str) -> str:
    facts = {
        "run": run,
        "dataset": automaton.dataset,
        "groups": ", ".join(automaton.candidate.groups),
        "columns": ", ".join(automaton.preprocessor.columns),
        "states": f"{automaton.states_summary()}: {', '.join(automaton.state_names)}",
        "topology": automaton.model.topology,
        "typical visit order": " ".join(automaton.state_names[s] for s in automaton.typical_visits),
        "fitness": f"{automaton.fitness:.4f}",
        **{name: f"{value:.4f}" for name, value in automaton.metrics.items()},
        **{f"provenance: {k}": str(v) for k, v in automaton.provenance.items()},
    }
    return pd.DataFrame({"value": facts}).to_html(header=False, escape=True)


def _graph(automaton: Automaton) -> str:
    """Laid out by Graphviz when ``dot`` is installed, by matplotlib otherwise."""
    caption = _note(f"Edges: probability of the move when leaving a state (shown when at least "
                    f"{dot.DEFAULT_THRESHOLD:g}); red: the typical visit order; double border: start states.")
    if shutil.which("dot") is None:
        return _img(_matplotlib_graph(automaton), "automaton graph") + caption
    svg = subprocess.run(["dot", "-Tsvg"], input=automaton.to_dot().encode("utf-8"), capture_output=True,
                         check=True).stdout
    return _img(svg, "automaton graph", "image/svg+xml") + caption


def _matplotlib_graph(automaton: Automaton) -> bytes:
    """The DOT output's nodes and edges, in the order of the HMM's hidden positions."""
    model, typical = automaton.model, list(automaton.typical_visits)
    emission_of = list(model.topology_.emission_of)
    on_path = set(zip(typical[:-1], typical[1:]))
    hidden = range(len(emission_of))
    return figures.automaton_graph(
        names=_hidden_names(automaton), stay=np.diag(model.transmat_),
        leave=dot.leave_probabilities(model.transmat_), starts=model.startprob_ >= dot.DEFAULT_THRESHOLD,
        highlighted={h for h in hidden if emission_of[h] in typical},
        highlighted_edges={(i, j) for i in hidden for j in hidden if (emission_of[i], emission_of[j]) in on_path},
        threshold=dot.DEFAULT_THRESHOLD,
    )


def _why(e: Explanation) -> str:
    """The report's copy of `evoskill explain` (evoskill.report.explain)."""
    def table(rows: list[dict]) -> str:
        return pd.DataFrame(rows).to_html(index=False, float_format=lambda v: f"{v:.4f}", escape=True)

    parts = [
        _note(f"{e.key}: fitness {e.fitness:.4f}, the product of one factor per metric (the weighted "
              f"geometric mean); most costly first."),
        table([{"metric": c.metric, "value": c.value, "weight": c.weight, "factor": c.factor, "log term": c.term}
               for c in e.contributions]),
        _note(f"Group gains: how well the chosen clusters explain each group; selection coherence "
              f"{e.selection_coherence:.4f}, set by the marked group."),
        _img(figures.group_gains([g.group for g in e.gains], [g.gain for g in e.gains], [g.selected for g in e.gains]),
             "group gains"),
        table([{"group": g.group, "gain": g.gain, "ratio": g.ratio, "selected": "yes" if g.selected else "no",
                "sets the coherence": "yes" if g.binding else ""} for g in e.gains]),
        _note("Runners-up that differ by one group or one gene (states, topology, drop rule, covariance), "
              "and the metric that fell:"),
    ]
    if e.runners_up:
        parts.append(table([
            {"change": r.detail if r.change == "group" else f"{r.change} {r.detail}", "fitness": r.fitness,
             "candidate": r.key, "fell": r.failure or r.fell or "", "chosen": r.chosen_value, "runner-up": r.value}
            for r in e.runners_up]))
    else:
        parts.append(_note("none was evaluated"))
    chosen = next((p.states for p in e.state_curve if p.chosen), None)
    parts.append(_note(f"Best fitness per fitted state count for {'+'.join(e.groups)}, from the run's evaluations:"))
    parts.append(_img(figures.state_curve([p.states for p in e.state_curve], [p.fitness for p in e.state_curve],
                                          chosen), "state-count curve"))
    return "\n".join(parts)


def _hidden_names(automaton: Automaton) -> list[str]:
    return [automaton.state_names[s] for s in automaton.model.topology_.emission_of]


def _qs_diagrams(automaton: Automaton, decoded) -> str:
    changed = [k for k, s in zip(decoded.keys, decoded.states) if not np.array_equal(s, automaton.sequences.get(k))]
    parts = [_note(f"the dataset decodes differently from the exported sequences ({', '.join(changed)}): it "
                   "changed since the run")] if changed else []
    for index, (key, t, states) in enumerate(zip(decoded.keys, decoded.t, decoded.states)):
        labels = None if decoded.labels is None else decoded.labels[index]
        parts.append(_img(figures.qs_diagram(key, t, states, automaton.state_names, labels), f"QS sequence of {key}"))
    if decoded.labels is None:
        parts.append(_note("the dataset has no reference labels"))
    return "\n".join(parts)


def _fitness(generations: pd.DataFrame) -> str:
    if generations.empty:
        return _note("no generation has finished yet")
    return _img(figures.fitness_curve(generations), "fitness over generations")


def _pareto(front: pd.DataFrame, names: list[str], automaton: Automaton) -> str:
    if front.empty:
        return _note("the run has no Pareto front yet")
    return _img(figures.pareto_front(front, names, automaton.candidate.key()), "Pareto front")


def _davies_bouldin(automaton: Automaton, X: np.ndarray) -> str:
    stride = -(-len(X) // DB_MAX_SAMPLES)
    counts = np.arange(2, max(int(automaton.settings.get("max_states", 12)), automaton.n_states) + 1)
    curve = validity_curve(X[::stride], counts, FCM(random_state=int(automaton.settings.get("seed", 0))))
    caption = _note(f"FCM on the exported feature set ({', '.join(automaton.candidate.groups)}; one sample in "
                    f"{stride}); lowest at {curve.best()} clusters.")
    return _img(figures.davies_bouldin_curve(curve.n_clusters, curve.values, automaton.n_states),
                "Davies-Bouldin curve") + caption


def _top_candidates(evaluations: pd.DataFrame) -> str:
    scored = evaluations[evaluations["failure"] == ""] if "failure" in evaluations else evaluations
    if "fidelity" in scored:  # a pruned candidate has no full score to rank
        scored = scored[scored["fidelity"] != "pruned"]
    if scored.empty:
        return _note("no candidate has been scored yet")
    top = scored.sort_values("fitness", ascending=False, kind="stable").drop_duplicates("key").head(TOP_CANDIDATES)
    columns = ["key", "fitness", *[m for m in METRICS if m in top], "fitted_states", "rca_clusters", "generation"]
    return top[columns].to_html(index=False, float_format=lambda v: f"{v:.4f}", escape=True)
