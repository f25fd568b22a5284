"""`evoskill decode`, `classify`, `evaluate` (automaton files) and `report` (a run folder)."""

from __future__ import annotations

import argparse
import json
from collections import Counter


def add_commands(commands) -> None:
    decode = commands.add_parser("decode", help="decode recordings into QS sequences with an automaton")
    decode.add_argument("automaton", metavar="AUTOMATON", help="automaton file (JSON)")
    decode.add_argument("dataset", metavar="DATASET", help="dataset folder or builtin:NAME")
    decode.add_argument("-o", "--out", metavar="CSV", required=True, help="table: recording, t, state")
    decode.set_defaults(handler=_decode)

    classify = commands.add_parser("classify", help="say which automaton explains each recording")
    classify.add_argument("automata", metavar="AUTOMATON", nargs="+", help="automaton files (JSON)")
    classify.add_argument("dataset", metavar="DATASET", help="dataset folder or builtin:NAME")
    classify.set_defaults(handler=_classify)

    evaluate = commands.add_parser("evaluate", help="score an automaton against a dataset's reference labels")
    evaluate.add_argument("automaton", metavar="AUTOMATON", help="automaton file (JSON)")
    evaluate.add_argument("dataset", metavar="DATASET", help="dataset folder or builtin:NAME, with labels")
    evaluate.add_argument(
        "--tolerance", type=int, metavar="SAMPLES",
        help="transition points this close count as matched (default: the automaton's min_dwell)",
    )
    evaluate.add_argument("--json", action="store_true", help="print the metrics as JSON")
    evaluate.set_defaults(handler=_evaluate)

    report = commands.add_parser("report", help="write an HTML report of a run")
    report.add_argument("run", metavar="RUN", help="run folder (results/<run>)")
    report.add_argument("-o", "--out", metavar="HTML", help="output page (default RUN/report.html)")
    report.add_argument("--dataset", metavar="PATH", help="the training dataset, if it moved since the run")
    report.set_defaults(handler=_report)


def _decode(args: argparse.Namespace) -> int:
    from evoskill import qs
    from evoskill.atomic import write_atomic
    from evoskill.automaton import Automaton
    from evoskill.data import load_dataset

    automaton = Automaton.load(args.automaton)
    decoded = automaton.decode(load_dataset(args.dataset))
    write_atomic(args.out, decoded.table(automaton.state_names).to_csv(index=False))
    print(f"QS sequences (visits; runs shorter than {automaton.min_dwell} samples absorbed):")
    for key, states in zip(decoded.keys, decoded.states):
        visits = qs.collapse(qs.filter_short_runs(states, automaton.min_dwell))
        print(f"  {key}: {' '.join(automaton.state_names[s] for s in visits)}")
    print(f"wrote {sum(map(len, decoded.states))} decoded samples of {len(decoded.keys)} recordings to {args.out}")
    return 0


def _classify(args: argparse.Namespace) -> int:
    from evoskill.automaton import Automaton
    from evoskill.automaton.classify import classify
    from evoskill.data import load_dataset

    automata = [Automaton.load(path) for path in args.automata]
    names = [a.name for a in automata]
    if len(set(names)) < len(names):  # the same run exported twice, say: tell them apart by path
        names = list(args.automata)
    table = classify(automata, names, load_dataset(args.dataset))
    print(table.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    counts = Counter(table["explained_by"])
    print("per-sample log-likelihoods; thresholds: " + ", ".join(
        f"{n} {a.classification['threshold']:.3f}" for n, a in zip(names, automata)))
    print("explained: " + ", ".join(f"{n} {counts[n]}" for n in [*names, "rejected"]))
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from evoskill.automaton import Automaton
    from evoskill.data import load_dataset

    automaton = Automaton.load(args.automaton)
    result = automaton.evaluate(load_dataset(args.dataset), args.tolerance)
    if args.json:
        print(json.dumps({"automaton": automaton.name, **result.as_dict()}, indent=1))
        return 0
    print(f"{automaton.name} on {args.dataset}: {result.n_samples} samples")
    print(f"  accuracy (optimal one-to-one matching)  {result.accuracy:.4f}")
    print(f"  NMI                                     {result.nmi:.4f}")
    print(f"  ARI                                     {result.ari:.4f}")
    print(
        f"  transition F1 (within {result.tolerance} samples)      {result.transition_f1:.4f}"
        f"  (precision {result.transition_precision:.4f}, recall {result.transition_recall:.4f})"
    )
    print(f"  states {result.n_states} ({result.n_states_used} used), labels {result.n_labels}")
    return 0


def _report(args: argparse.Namespace) -> int:
    from evoskill.report import write_report

    print(f"wrote {write_report(args.run, args.out, args.dataset)}")
    return 0
