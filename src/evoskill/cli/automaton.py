"""`evoskill decode`, `classify`, `evaluate` (automaton files) and `report` (a run folder)."""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

from evoskill.cli.output import add_command, add_json, print_json
from evoskill.cli.outputs import check_output, count, dataset_inputs
from evoskill.errors import EvoskillError


def add_commands(commands) -> None:
    decode = add_command(
        commands, "decode", "decode recordings into QS sequences with an automaton",
        "Replay the automaton's preprocessing on each recording, decode its QS sequence (Viterbi, with the "
        "automaton's indeterminacy rule), write every sample's state as CSV and print each recording's "
        "visit sequence.",
        "evoskill decode results/robonaut-demo/best/automaton.json builtin:robonaut -o states.csv",
    )
    decode.add_argument("automaton", metavar="AUTOMATON",
                        help="automaton file (JSON), e.g. RUN_DIR/best/automaton.json")
    decode.add_argument("dataset", metavar="DATASET", help="dataset folder or builtin:NAME")
    decode.add_argument("-o", "--out", metavar="CSV", required=True, help="table: recording, t, state")
    decode.add_argument("--force", action="store_true", help="replace an existing output file")
    add_json(decode, "the summary (the CSV is written all the same)")
    decode.set_defaults(handler=_decode)

    classify = add_command(
        commands, "classify", "say which automaton explains each recording",
        "Score every recording under each automaton (per-sample log-likelihood) and give it to the one "
        "that accepts it by the widest margin over its calibrated threshold; a recording no automaton "
        "accepts is rejected.",
        "evoskill classify reach.json grasp.json new-recordings/",
    )
    classify.usage = "evoskill classify [-h] [--json] AUTOMATON [AUTOMATON ...] DATASET"
    classify.add_argument("paths", metavar="AUTOMATON... DATASET",
                          nargs="+", help="automaton files (JSON), one or more, then a dataset folder or builtin:NAME")
    add_json(classify, "the table, thresholds and counts")
    classify.set_defaults(handler=_classify, parser=classify)

    evaluate = add_command(
        commands, "evaluate", "score an automaton against a dataset's reference labels",
        "Compare the decoded QS sequences with the recordings' reference labels: accuracy after the best "
        "one-to-one matching of states to labels, NMI, ARI and the F1 of the transition points.",
        "evoskill evaluate results/robonaut-demo/best/automaton.json builtin:robonaut --json",
    )
    evaluate.add_argument("automaton", metavar="AUTOMATON", help="automaton file (JSON)")
    evaluate.add_argument("dataset", metavar="DATASET", help="dataset folder or builtin:NAME, with labels")
    evaluate.add_argument(
        "--tolerance", type=count(0), metavar="SAMPLES",
        help="transition points this close count as matched (default: the automaton's min_dwell)",
    )
    add_json(evaluate, "the metrics")
    evaluate.set_defaults(handler=_evaluate)

    report = add_command(
        commands, "report", "write an HTML report of a run",
        "Write one self-contained HTML page of a run: the exported automaton and its graph, why these "
        "groups (evoskill explain), the transition matrix, the QS sequences against the reference labels, "
        "fitness over generations, the Pareto front (nsga2), the Davies-Bouldin curve and the top "
        "candidates.",
        "evoskill report results/robonaut-demo -o robonaut.html",
    )
    report.add_argument("run", metavar="RUN", help="run folder (results/<run>) with an exported best/automaton.json")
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
    visits = {
        key: [automaton.state_names[s] for s in qs.collapse(qs.filter_short_runs(states, automaton.min_dwell))]
        for key, states in zip(decoded.keys, decoded.states)
    }
    samples = sum(map(len, decoded.states))
    if args.json:
        print_json({"automaton": automaton.name, "dataset": args.dataset, "min_dwell": automaton.min_dwell,
                    "samples": samples, "recordings": len(decoded.keys), "out": args.out, "visits": visits})
        return 0
    print(f"QS sequences (visits; runs shorter than {automaton.min_dwell} samples absorbed):")
    for key, names in visits.items():
        print(f"  {key}: {' '.join(names)}")
    print(f"wrote {samples} decoded samples of {len(decoded.keys)} recordings to {args.out}")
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
    counts = Counter(table["explained_by"])
    thresholds = {n: a.classification["threshold"] for n, a in zip(names, automata)}
    if args.json:
        print_json({
            "recordings": [
                {"recording": row["recording"], "explained_by": row["explained_by"],
                 "loglik": {n: float(row[n]) for n in names}}
                for row in table.to_dict("records")
            ],
            "thresholds": thresholds,
            "explained": {n: counts[n] for n in [*names, REJECTED]},
        })
        return 0
    print(table.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    print("per-sample log-likelihoods; thresholds: " + ", ".join(f"{n} {t:.3f}" for n, t in thresholds.items()))
    print("explained: " + ", ".join(f"{n} {counts[n]}" for n in [*names, REJECTED]))
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from evoskill.automaton import Automaton
    from evoskill.data import load_dataset

    automaton = Automaton.load(args.automaton)
    result = automaton.evaluate(load_dataset(args.dataset), args.tolerance)
    if args.json:
        print_json({"automaton": automaton.name, **result.as_dict()})
        return 0
    print(f"{automaton.name} on {args.dataset}: {result.n_samples} samples")
    print(f"  accuracy (optimal one-to-one matching)  {result.accuracy:.4f}")
    print(f"  NMI                                     {result.nmi:.4f}")
    print(f"  ARI                                     {result.ari:.4f}")
    print(
        f"  transition F1 (within {result.tolerance} samples)      {result.transition_f1:.4f}"
        f"  (precision {result.transition_precision:.4f}, recall {result.transition_recall:.4f})"
    )
    print(f"  states {result.n_states} ({result.n_states_used} used), labels {result.n_labels}; "
          f"{automaton.states_summary()}")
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
