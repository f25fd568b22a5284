"""`evoskill decode`, `classify`, `evaluate` (automaton files) and `report` (a run folder)."""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

from evoskill.cli.outputs import check_output, count, dataset_inputs
from evoskill.errors import EvoskillError


def add_commands(commands) -> None:
    decode = commands.add_parser("decode", help="decode recordings into QS sequences with an automaton")
    decode.add_argument("automaton", metavar="AUTOMATON", help="automaton file (JSON)")
    decode.add_argument("dataset", metavar="DATASET", help="dataset folder or builtin:NAME")
    decode.add_argument("-o", "--out", metavar="CSV", required=True, help="table: recording, t, state")
    decode.add_argument("--force", action="store_true", help="replace an existing output file")
    decode.set_defaults(handler=_decode)

    classify = commands.add_parser(
        "classify", help="say which automaton explains each recording",
        usage="evoskill classify [-h] AUTOMATON [AUTOMATON ...] DATASET",
    )
    classify.add_argument("paths", metavar="AUTOMATON... DATASET",
                          nargs="+", help="automaton files (JSON), then a dataset folder or builtin:NAME")
    classify.set_defaults(handler=_classify, parser=classify)

    evaluate = commands.add_parser("evaluate", help="score an automaton against a dataset's reference labels")
    evaluate.add_argument("automaton", metavar="AUTOMATON", help="automaton file (JSON)")
    evaluate.add_argument("dataset", metavar="DATASET", help="dataset folder or builtin:NAME, with labels")
    evaluate.add_argument(
        "--tolerance", type=count(0), metavar="SAMPLES",
        help="transition points this close count as matched (default: the automaton's min_dwell)",
    )
    evaluate.add_argument("--json", action="store_true", help="print the metrics as JSON")
    evaluate.set_defaults(handler=_evaluate)

    report = commands.add_parser("report", help="write an HTML report of a run")
    report.add_argument("run", metavar="RUN", help="run folder (results/<run>)")
    report.add_argument("-o", "--out", metavar="HTML", help="output page (default RUN/report.html)")
    report.add_argument("--dataset", metavar="PATH", help="the training dataset, if it moved since the run")
    report.add_argument("--force", action="store_true", help="replace an existing output page")
    report.set_defaults(handler=_report)


def _decode(args: argparse.Namespace) -> int:
    from evoskill import qs
    from evoskill.atomic import write_atomic
    from evoskill.automaton import Automaton
    from evoskill.data import load_dataset

    check_output(args.out, force=args.force, inputs=[args.automaton, *dataset_inputs(args.dataset)])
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
    from evoskill.automaton.classify import REJECTED, classify
    from evoskill.data import load_dataset

    *paths, dataset = args.paths
    if not paths:
        args.parser.error("give one or more AUTOMATON files, then the DATASET")
    for index, path in enumerate(paths):
        if any(Path(path).resolve() == Path(other).resolve() for other in paths[:index]):
            raise EvoskillError(f"automaton file {path} is given twice")
    automata = [Automaton.load(path) for path in paths]
    names = [a.name for a in automata]
    if len(set(names)) < len(names) or REJECTED in names:  # e.g. the same run exported twice: tell apart by path
        names = list(paths)
    table = classify(automata, names, load_dataset(dataset))
    print(table.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    counts = Counter(table["explained_by"])
    print("per-sample log-likelihoods; thresholds: " + ", ".join(
        f"{n} {a.classification['threshold']:.3f}" for n, a in zip(names, automata)))
    print("explained: " + ", ".join(f"{n} {counts[n]}" for n in [*names, REJECTED]))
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
    from evoskill.report.page import default_output
    from evoskill.search.store import RunFolder

    folder = RunFolder(args.run)
    automaton = folder.best_dir / "automaton.json"
    dataset = args.dataset if args.dataset is not None else folder.info()["dataset"]
    out = check_output(args.out or default_output(args.run), force=args.force,
                       inputs=[*folder.records(), automaton, *dataset_inputs(dataset)])
    print(f"wrote {write_report(args.run, out, args.dataset)}")
    return 0
