"""`evoskill run`, `resume`, `status` and `export`: the search jobs and their run folders."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from evoskill.cli import explain
from evoskill.cli.output import add_command, add_json, print_json, score_document
from evoskill.cli.outputs import check_output

INTERRUPTED = 130


def add_commands(commands) -> None:
    run = add_command(
        commands, "run", "launch a search from a search file",
        "Create a run folder (default results/<search name>) and evolve sensor-group subsets, state counts "
        "and topologies with the search file's engine (ga, pso or nsga2), checkpointing every generation. "
        "At the end the best automaton is exported to RUN_DIR/best/. Generation lines go to stdout; the "
        "progress (evaluations done / planned, evaluations per second, best so far, ETA of the whole run) "
        "to stderr: a live bar on a terminal, a line every 10 s elsewhere.",
        "evoskill run searches/robonaut-demo.toml --workers 2 --time-limit 600",
    )
    run.add_argument("search_file", metavar="SEARCH_FILE", help="search file (TOML), e.g. searches/robonaut-demo.toml")
    run.add_argument("--dataset", metavar="PATH", help="dataset folder or builtin:NAME (overrides the file)")
    run.add_argument("--out", metavar="RUN_DIR",
                     help="new run folder, created with its parent folders (default results/<search name>)")
    run.add_argument("--seed", type=int, metavar="N", help="run seed")
    run.add_argument("--population", type=int, metavar="N", help="population size")
    _add_limit_options(run)
    _add_session_options(run)
    run.set_defaults(handler=_run)

    resume = add_command(
        commands, "resume", "resume a search from its run folder",
        "Continue a run from its latest usable checkpoint. New limits are kept in the run "
        "folder; raising them continues a finished run exactly as if it had been started with them.",
        "evoskill resume results/robonaut-demo --generations 20",
    )
    resume.add_argument("run_dir", metavar="RUN_DIR", help="run folder written by `evoskill run`")
    _add_limit_options(resume)
    _add_session_options(resume)
    resume.set_defaults(handler=_resume)

    status = add_command(
        commands, "status", "summarise a finished or running run",
        "Say whether a run is running, finished or interrupted, how far it got, and its best candidate "
        "with the metrics behind its fitness. Reads the run folder only; safe while the run goes on.",
        "evoskill status results/robonaut-demo --json",
    )
    status.add_argument("run_dir", metavar="RUN_DIR", help="run folder written by `evoskill run`")
    add_json(status, "the summary")
    status.set_defaults(handler=_status)

    explain.add_commands(commands)  # between status and export: the order of the workflow

    export = add_command(
        commands, "export", "export the best automaton of a run",
        "Fit the run's best candidate again, exactly as the search scored it, and write the automaton as "
        "JSON (docs/automaton.md) or as Graphviz DOT text.",
        "evoskill export results/robonaut-demo --format dot -o robonaut.dot",
    )
    export.add_argument("run_dir", metavar="RUN_DIR", help="run folder written by `evoskill run`")
    export.add_argument("--format", choices=("json", "dot"), default="json", help="output format (default json)")
    export.add_argument("-o", "--output", metavar="FILE", help="output file (default RUN_DIR/best/automaton.FORMAT)")
    export.add_argument("--force", action="store_true", help="replace an existing output file")
    export.set_defaults(handler=_export)


def _add_limit_options(parser: argparse.ArgumentParser) -> None:
    """When a run stops; the file's values unless given."""
    parser.add_argument("--generations", type=int, metavar="N", help="number of generations")
    parser.add_argument("--time-limit", type=float, metavar="SECONDS",
                        help="stop after the generation that crosses this many seconds (summed over sessions)")
    parser.add_argument("--stagnation", type=int, metavar="N",
                        help="stop after this many generations without improvement")


def _limits(args: argparse.Namespace) -> dict:
    return {
        key: value for key, value in (
            ("generations", args.generations), ("time_limit", args.time_limit), ("stagnation", args.stagnation),
        ) if value is not None
    }


def _add_session_options(parser: argparse.ArgumentParser) -> None:
    """Options that change how a run is computed, never its result."""
    parser.add_argument("--workers", type=int, metavar="N", help="parallel worker processes")
    parser.add_argument("--backend", choices=("loky", "dask"), help="where evaluations run (default loky)")
    parser.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler address (with --backend dask)")
    parser.add_argument("--quiet", action="store_true", help="print nothing but errors (and the --json summary)")
    add_json(parser, "the final summary (the run's lines then go to stderr)")


def _run(args: argparse.Namespace) -> int:
    from evoskill.search import load_search, with_overrides
    from evoskill.search.run import create

    spec, dataset = load_search(args.search_file, args.dataset)
    overrides = {
        key: value for key, value in (
            ("seed", args.seed), ("population", args.population), ("workers", args.workers),
            ("backend", args.backend), ("scheduler", args.scheduler),
        ) if value is not None
    } | _limits(args)
    spec = with_overrides(spec, **overrides)
    _check_scheduler(spec)  # everything validated before the folder is made
    out = Path(args.out) if args.out else Path("results") / spec.name
    folder = create(spec, Path(args.search_file), out, overrides, dataset)
    return _search(folder, args, dataset)


def _resume(args: argparse.Namespace) -> int:
    from evoskill.search.config import with_overrides
    from evoskill.search.store import RunFolder

    folder = RunFolder(args.run_dir)
    limits = _limits(args)
    folder.check()  # everything validated before run.json takes the new limits
    _check_version(folder)
    _check_scheduler(with_overrides(folder.spec(), **limits, workers=args.workers, backend=args.backend,
                                    scheduler=args.scheduler))
    dataset = folder.dataset()
    if limits:
        with folder.lock():  # not while another process runs it
            folder.update_overrides(limits)
    return _search(folder, args, dataset)


def _check_version(folder) -> None:
    """A run resumes only with the evoskill that started it: another version may score the same
    candidate differently, and the run would mix two scorers' fitness."""
    from evoskill import __version__
    from evoskill.errors import EvoskillError

    started = folder.info().get("evoskill_version")
    if started is not None and started != __version__:
        raise EvoskillError(
            f"{folder.run_file}: the run was started with evoskill {started}, this is evoskill {__version__}; "
            f"resuming would mix the fitness of two scorers. Resume it with evoskill {started}, or start a new run")


def _check_scheduler(spec) -> None:
    from evoskill.errors import EvoskillError

    if spec.scheduler is not None and spec.backend != "dask":
        raise EvoskillError(f"a Dask scheduler ({spec.scheduler}) is used only with --backend dask (backend is {spec.backend})")


def _search(folder, args: argparse.Namespace, dataset) -> int:
    from evoskill.search.config import with_overrides
    from evoskill.search.progress import Console
    from evoskill.search.run import Search
    from evoskill.search.signals import Stopped

    console = Console(quiet=args.quiet, out=sys.stderr if args.json else sys.stdout)
    spec = with_overrides(folder.spec(), workers=args.workers, backend=args.backend, scheduler=args.scheduler)
    options = spec.search
    console.message(
        f"{spec.name}: {options.algorithm}, population {options.population}, {_plural(options.generations, 'generation')}, "
        f"on {dataset!r}; {spec.workers} worker(s) ({spec.backend}); run folder {folder.path}"
    )
    search = Search(folder, dataset, console)
    stopped = None
    with console:  # the progress display ends with the search
        try:
            state = search.run(spec.workers, spec.backend, spec.scheduler)
        except Stopped as stop:
            stopped = stop
    if stopped is not None:
        done = search.state.generation if search.state else 0
        console.message(
            f"stopped by {stopped}: {done} generation(s) are checkpointed in {folder.path}; "
            f"continue with `evoskill resume {folder.path}`"
        )
        if args.json:
            print_json({**run_summary(folder), "stopped": str(stopped), "exported": None})
        return INTERRUPTED
    best = state.best
    console.message(
        f"finished ({state.finished}) after {state.generation} generation(s)"
        + (" and the final sweep; " if state.sweep else "; ")
        + (f"best {best['fitness']:.4f}: {best['key']}" if best else "no candidate was scored")
    )
    exported = _export_at_end(folder, console) if best else None
    if args.json:
        print_json({**run_summary(folder), "stopped": None, "exported": exported})
    return 0


def _export_at_end(folder, console) -> str | None:
    """Write best/ at the end of a run; its path, or None if this installation cannot."""
    from evoskill.errors import EvoskillError
    from evoskill.automaton.export import FORMATS, default_path, export_best

    try:
        automaton = export_best(folder, {fmt: default_path(folder, fmt) for fmt in FORMATS})
    except ImportError:
        console.message("the automaton export is not available in this installation; skipped best/")
        return None
    except Exception as error:  # the run itself is complete and checkpointed: say how to retry
        raise EvoskillError(
            f"the search finished, but exporting its best automaton failed ({type(error).__name__}: {error}); "
            f"retry with `evoskill export {folder.path}`"
        ) from error
    console.message(f"wrote the best automaton to {folder.best_dir}/: {automaton.states_summary()}")
    return str(folder.best_dir)


def run_summary(folder) -> dict:
    """What `status` reports (and `run --json` at the end): docs/json.md, "status"."""
    from evoskill.search.run import RunState

    body, note = folder.checkpoint()
    spec = folder.spec()
    if folder.is_running():
        state = "running"
    else:
        sweep_due = RunState(**body).sweep_due(spec.search)
        state = "finished" if body["finished"] and not sweep_due else "interrupted"
    log, sweep = body["log"], body.get("sweep")
    best = folder.best_score() if body["best"] else None
    table = folder.evaluations()
    return {
        "run": str(folder.path), "name": spec.name, "algorithm": spec.search.algorithm, "seed": spec.seed,
        "state": state, "finished": body["finished"], "warning": note,
        "generations": body["generation"], "generations_planned": spec.search.generations,
        "elapsed_s": body["elapsed"],
        "evaluations": sum(row["evaluations"] for row in log) + (sweep["evaluations"] if sweep else 0),
        "failed": int((table["failure"] != "").sum()),
        "pruned": int((table["fidelity"] == "pruned").sum()) if "fidelity" in table else 0,
        "cache_hits": sum(row["cache_hits"] for row in log),
        "sweep": None if sweep is None else {
            "evaluations": sweep["evaluations"], "cache_hits": sweep["cache_hits"], "seconds": sweep["seconds"],
            "forward_evaluations": sweep.get("forward_evaluations", 0),  # 0 before 0.15.0
            "best_before": sweep["best_before"],
        },
        "best": None if best is None else score_document(best),
        "last_generation": {k: log[-1][k] for k in ("mean_fitness", "diversity")} if log else None,
    }


def _status(args: argparse.Namespace) -> int:
    from evoskill.search.store import RunFolder

    folder = RunFolder(args.run_dir)
    summary = run_summary(folder)
    if args.json:
        print_json(summary)
        return 0
    if summary["warning"]:
        print(f"evoskill status: warning: {summary['warning']}", file=sys.stderr)
    state = {
        "running": "running", "finished": f"finished ({summary['finished']})",
        "interrupted": f"interrupted; continue with `evoskill resume {folder.path}`",
    }[summary["state"]]
    print(f"{summary['name']} ({summary['algorithm']}, seed {summary['seed']}) in {folder.path}: {state}")
    print(f"  generations  {summary['generations']}/{summary['generations_planned']}, {summary['elapsed_s']:.1f} s")
    pruned = f", {summary['pruned']} pruned" if summary["pruned"] else ""
    print(f"  evaluations  {summary['evaluations']} ({summary['failed']} failed{pruned}), cache hits {summary['cache_hits']}")
    sweep = summary["sweep"]
    if sweep:
        before = sweep["best_before"]
        change = "kept the best" if before["key"] == summary["best"]["key"] else (
            f"replaced {before['fitness']:.4f} {before['key']}")
        print(f"  final sweep  {sweep['evaluations']} evaluations ({sweep['forward_evaluations']} of them forward "
              f"selection), cache hits {sweep['cache_hits']}; {change}")
    best = summary["best"]
    if best:
        print(f"  best         {best['fitness']:.4f}  {best['key']}  ({best['fitted_states']} fitted states)")
        print("  metrics      " + ", ".join(f"{m} {v:.3f}" for m, v in best["metrics"].items()))
        print(f"  why          evoskill explain {folder.path}")
    if summary["last_generation"]:
        last = summary["last_generation"]
        print(f"  last gen     mean {last['mean_fitness']:.4f}, diversity {last['diversity']:.3f}")
    return 0


def _export(args: argparse.Namespace) -> int:
    from evoskill.errors import EvoskillError
    from evoskill.automaton.export import default_path, export_best
    from evoskill.search.store import RunFolder

    folder = RunFolder(args.run_dir)
    folder.spec()  # a clear error for a folder that is no run
    path = Path(args.output) if args.output else default_path(folder, args.format)
    check_output(path, force=args.force, inputs=folder.records(), default=args.output is None)
    try:
        automaton = export_best(folder, {args.format: path})
    except ImportError as error:
        raise EvoskillError(f"the automaton export is not available in this installation ({error})") from None
    print(f"wrote the best automaton ({args.format}) to {path}: {automaton.states_summary()}")
    return 0


def _plural(n: int, noun: str) -> str:
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"
