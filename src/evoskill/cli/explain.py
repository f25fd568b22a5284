"""`evoskill explain`: why a run chose its groups (the reasoning lives in evoskill.report.explain)."""

from __future__ import annotations

import argparse

from evoskill.cli.output import add_command, add_json, print_json


def add_commands(commands) -> None:
    explain = add_command(
        commands, "explain", "say why a run chose its groups, states and topology",
        "Explain a run's best candidate (or an exported automaton's): what each metric contributed to "
        "the fitness, every group's gain (how well the chosen candidate's RCA clusters explain it) and whether it was "
        "selected, the best runners-up that differ by one group or one gene (states, topology, drop rule, "
        "covariance) with "
        "the metric that fell, and the fitness against the state count for the chosen groups. Reads the "
        "evaluations already made; fits nothing when the run has exported its automaton.",
        "evoskill explain results/robonaut-demo\n"
        "evoskill explain results/robonaut-demo/best/automaton.json --json",
    )
    explain.add_argument("target", metavar="RUN_OR_AUTOMATON",
                         help="run folder, or automaton file (JSON; in RUN_DIR/best/ its run is read too)")
    explain.add_argument("--dataset", metavar="PATH",
                         help="the training dataset (needed for an automaton outside a run folder, "
                              "or if the run's dataset moved)")
    add_json(explain, "the explanation")
    explain.set_defaults(handler=_explain)


def _explain(args: argparse.Namespace) -> int:
    from evoskill.report.explain import explain

    explanation = explain(args.target, args.dataset)
    if args.json:
        print_json(explanation.as_dict())
    else:
        print("\n".join(lines(explanation)))
    return 0


def lines(e) -> list[str]:
    fitted = f"{e.fitted_states} fitted states, " if e.fitted_states is not None else ""
    out = [f"{e.key}: fitness {e.fitness:.4f} ({fitted}{e.evaluations} evaluations of the run read)", ""]
    out += ["What each metric costs (the fitness is the product of the factors; most costly first):"]
    out += _table(["metric", "value", "weight", "factor", "log term"],
                  [[c.metric, f"{c.value:.4f}", f"{c.weight:g}", f"{c.factor:.4f}", f"{c.term:.4f}"]
                   for c in e.contributions])
    out += ["", f"Group gains (how well the chosen clusters explain each group; selection coherence "
                f"{e.selection_coherence:.4f}):"]
    out += _table(["group", "gain", "ratio", "selected", ""],
                  [[g.group, f"{g.gain:.4f}", f"{g.ratio:.4f}", "yes" if g.selected else "no",
                    "<- sets the coherence" if g.binding else ""] for g in e.gains])
    out += ["", "Runners-up (one change each) and why they lost:"]
    out += _table(["change", "fitness", "candidate", "why"],
                  [[_change(r), f"{r.fitness:.4f}", r.key, _why(r)] for r in e.runners_up]) if e.runners_up else [
        "  none evaluated"]
    out += ["", f"State-count curve (best fitness per fitted state count, groups {'+'.join(e.groups)}):"]
    out += _table(["states", "fitness", "candidate"],
                  [[str(p.states), f"{p.fitness:.4f}", p.key + ("  (chosen)" if p.chosen else "")]
                   for p in e.state_curve])
    return out


def _change(r) -> str:
    return r.detail if r.change == "group" else f"{r.change} {r.detail}"


def _why(r) -> str:
    if r.failure:
        return f"failed: {r.failure}"
    if r.fell is None:
        return "no metric fell"
    return f"{r.fell} {r.chosen_value:.3f} -> {r.value:.3f}"


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    widths = [max(len(row[i]) for row in [header, *rows]) for i in range(len(header))]
    return ["  " + "  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip() for row in [header, *rows]]
