"""`evoskill run`, `resume`, `status` and `export`: the search jobs and their run folders."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from evoskill.cli.outputs import check_output

COMMANDS = {
    "run": "launch a search from a search file",
    "resume": "resume a search from its run folder",
    "status": "summarise a finished or running run",
    "export": "export the best automaton of a run",
}
INTERRUPTED = 130


def add_commands(commands) -> None:
    run = commands.add_parser("run", help=COMMANDS["run"])
    run.add_argument("search_file", metavar="SEARCH_FILE", help="search file (TOML)")
    run.add_argument("--dataset", metavar="PATH", help="dataset folder or builtin:NAME (overrides the file)")
    run.add_argument("--out", metavar="RUN_DIR",
                     help="new run folder, created with its parent folders (default results/<search name>)")
    run.add_argument("--seed", type=int, metavar="N", help="run seed")
    run.add_argument("--population", type=int, metavar="N", help="population size")
    _add_limit_options(run)
    _add_session_options(run)
    run.set_defaults(handler=_run)

    resume = commands.add_parser(
        "resume", help=COMMANDS["resume"],
        description="Continue a run from its latest usable checkpoint. New limits are kept in the run "
                    "folder; raising them continues a finished run exactly as if it had been started with them.",
    )
    resume.add_argument("run_dir", metavar="RUN_DIR")
    _add_limit_options(resume)
    _add_session_options(resume)
    resume.set_defaults(handler=_resume)

    status = commands.add_parser("status", help=COMMANDS["status"])
    status.add_argument("run_dir", metavar="RUN_DIR")
    status.set_defaults(handler=_status)

    export = commands.add_parser("export", help=COMMANDS["export"])
    export.add_argument("run_dir", metavar="RUN_DIR")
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
    parser.add_argument("--quiet", action="store_true", help="print nothing but errors")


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
    _check_scheduler(with_overrides(folder.spec(), **limits, workers=args.workers, backend=args.backend,
                                    scheduler=args.scheduler))
    dataset = folder.dataset()
    if limits:
        with folder.lock():  # not while another process runs it
            folder.update_overrides(limits)
    return _search(folder, args, dataset)


def _check_scheduler(spec) -> None:
    from evoskill.errors import EvoskillError

    if spec.scheduler is not None and spec.backend != "dask":
        raise EvoskillError(f"a Dask scheduler ({spec.scheduler}) is used only with --backend dask (backend is {spec.backend})")


def _search(folder, args: argparse.Namespace, dataset) -> int:
    from evoskill.search.config import with_overrides
    from evoskill.search.progress import Console
    from evoskill.search.run import Search
    from evoskill.search.signals import Stopped

    console = Console(quiet=args.quiet)
    spec = with_overrides(folder.spec(), workers=args.workers, backend=args.backend, scheduler=args.scheduler)
    options = spec.search
    console.message(
        f"{spec.name}: {options.algorithm}, population {options.population}, {_plural(options.generations, 'generation')}, "
        f"on {dataset!r}; {spec.workers} worker(s) ({spec.backend}); run folder {folder.path}"
    )
    search = Search(folder, dataset, console)
    try:
        state = search.run(spec.workers, spec.backend, spec.scheduler)
    except Stopped as stop:
        done = search.state.generation if search.state else 0
        console.message(
            f"stopped by {stop}: {done} generation(s) are checkpointed in {folder.path}; "
            f"continue with `evoskill resume {folder.path}`"
        )
        return INTERRUPTED
    best = state.best
    console.message(
        f"finished ({state.finished}) after {state.generation} generation(s); "
        + (f"best {best['fitness']:.4f}: {best['key']}" if best else "no candidate was scored")
    )
    if best:
        _export_at_end(folder, console)
    return 0


def _export_at_end(folder, console) -> None:
    from evoskill.errors import EvoskillError
    from evoskill.automaton.export import FORMATS, default_path, export_best

    try:
        export_best(folder, {fmt: default_path(folder, fmt) for fmt in FORMATS})
    except ImportError:
        console.message("the automaton export is not available in this installation; skipped best/")
        return
    except Exception as error:  # the run itself is complete and checkpointed: say how to retry
        raise EvoskillError(
            f"the search finished, but exporting its best automaton failed ({type(error).__name__}: {error}); "
            f"retry with `evoskill export {folder.path}`"
        ) from error
    console.message(f"wrote the best automaton to {folder.best_dir}/")


def _status(args: argparse.Namespace) -> int:
    from evoskill.search.store import RunFolder

    folder = RunFolder(args.run_dir)
    spec = folder.spec()
    body, note = folder.checkpoint()
    if note:
        print(f"evoskill status: warning: {note}", file=sys.stderr)
    if folder.is_running():
        state = "running"
    elif body["finished"]:
        state = f"finished ({body['finished']})"
    else:
        state = f"interrupted; continue with `evoskill resume {folder.path}`"
    log = body["log"]
    evaluations = sum(row["evaluations"] for row in log)
    hits = sum(row["cache_hits"] for row in log)
    failed = int((folder.evaluations()["failure"] != "").sum())
    print(f"{spec.name} ({spec.search.algorithm}, seed {spec.seed}) in {folder.path}: {state}")
    print(f"  generations  {body['generation']}/{spec.search.generations}, {body['elapsed']:.1f} s")
    print(f"  evaluations  {evaluations} ({failed} failed), cache hits {hits}")
    if body["best"]:
        print(f"  best         {body['best']['fitness']:.4f}  {body['best']['key']}")
    if log:
        last = log[-1]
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
        export_best(folder, {args.format: path})
    except ImportError as error:
        raise EvoskillError(f"the automaton export is not available in this installation ({error})") from None
    print(f"wrote the best automaton ({args.format}) to {path}")
    return 0


def _plural(n: int, noun: str) -> str:
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"
