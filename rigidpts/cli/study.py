"""``rigidpts study``: run an ensemble study, show a store's status, report its analysis.

    rigidpts study run STUDY.toml --out DIR [--workers K | --dask ADDRESS|local] [--extend]
    rigidpts study status DIR [--json]
    rigidpts study report DIR [--json] [--figures OUTDIR]
    rigidpts study verify DIR [--repair] [--json]

``run`` skips finished tasks, so rerunning it resumes; it exits 1 when some task failed
(rerun to retry), 130 when interrupted. A store holds one study: running another study
file into it is refused unless ``--extend`` says it is the same study grown (more seeds,
sizes, measurements). ``verify`` checks every file of a store against its manifest (rows,
bytes, SHA-256) and exits 1 if one is damaged; ``--repair`` sets damaged files aside in
``DIR/damaged/`` so that the next ``run`` computes their tasks again (``run`` itself does this
before it skips finished tasks). See docs/studies.md.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from rigidpts.cli.common import (
    check_count,
    check_output,
    check_positive,
    check_seed,
    print_json,
    print_table,
)

__all__ = ["add_parser", "run"]


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("study", help="ensemble studies: run, status, report",
                       description="Run a study file into a store of Parquet tables, show "
                       "its status, and report the scaling analysis beside the paper.")
    ss = p.add_subparsers(dest="study_command", required=True,
                          metavar="{run,status,report,verify}",
                          help="run: run or resume a study; status: tasks done per table;"
                          " report: the scaling analysis; verify: find (and --repair)"
                          " damaged files")

    r = ss.add_parser("run", help="run (or resume) a study",
                      description="Run every unfinished task of a study file into a store"
                      " (Parquet tables). Finished tasks are skipped, so rerunning resumes.")
    r.add_argument("study", help="a study file (TOML), e.g. examples/quick.toml")
    r.add_argument("--out", required=True, help="the store directory (created if missing)")
    r.add_argument("--extend", action="store_true",
                   help="make this study file the store's study although it differs from"
                   " the one in the store (without it that is refused): finished tasks both"
                   " share are kept, the others are set aside in retired/")
    r.add_argument("--workers", type=int,
                   help="local worker processes (default: all CPUs; 1: in-process); with "
                   "--dask local, the LocalCluster's workers")
    r.add_argument("--dask", metavar="ADDRESS",
                   help="run on Dask: a scheduler address (tcp://host:8786) or 'local' "
                   "for a LocalCluster")
    r.add_argument("--max-tasks", type=int, metavar="K",
                   help="start at most K >= 1 tasks, then stop (the rest resumes)")
    r.add_argument("--max-seconds", type=float, metavar="T",
                   help="stop starting tasks after T > 0 seconds (the rest resumes)")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.add_argument("--json", action="store_true", help="print the run summary as JSON")
    r.set_defaults(func=run_cmd)

    s = ss.add_parser("status", help="tasks done / total per table of a store",
                      description="Tasks done, failed and total per table of a store, and"
                      " its last run.")
    s.add_argument("dir", help="the store directory")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.set_defaults(func=status_cmd)

    rep = ss.add_parser("report", help="exponents and fits beside the paper's; figures",
                        description="Fit every exponent and constant the store's"
                        " measurements allow (95 % bootstrap intervals over packings) and"
                        " set them beside the paper's values.")
    rep.add_argument("dir", help="the store directory")
    rep.add_argument("--json", action="store_true", help="print one JSON object")
    rep.add_argument("--figures", metavar="OUTDIR",
                     help="write report.md, report.json, r0_per_packing.csv and the "
                     "figures (PNG and PDF) here")
    rep.add_argument("--boot", type=int, default=1000,
                     help="bootstrap resamples of the power-law fits (default 1000)")
    rep.add_argument("--seed", type=int, default=0, help="bootstrap seed")
    ch = rep.add_argument_group("analysis choices (rigidpts.scaling.choices; default: the "
                                "baseline)")
    ch.add_argument("--choices", choices=("baseline", "paper"), default="baseline",
                    help="start from rigidpts' baseline or the paper's choices (grid R0, "
                    "<P>_g, fixed-dphi averages, decompress, dphi = 0.001 left out, no "
                    "saturation rule); the flags below change it")
    ch.add_argument("--r0", choices=("exact", "grid"),
                    help="R0 from entry events (exact) or the first grid size with dn > 0")
    ch.add_argument("--x", choices=("pressure", "dphi"), help="x-axis of the nu fit")
    ch.add_argument("--average", choices=("dphi", "pressure_bins", "states"),
                    help="points of the fit: fixed dphi, logarithmic bins, every state")
    ch.add_argument("--bins", type=int, help="bins of --average pressure_bins (default 12)")
    ch.add_argument("--max-saturated", type=float, metavar="F",
                    help="leave out a point where more than this fraction of sweeps has "
                    "R0 = L (baseline 0.5)")
    ch.add_argument("--centers", choices=("all", "first"),
                    help="every sweep's centre, or the box centre only")
    ch.add_argument("--mu-sizes", nargs=2, metavar=("RMIN", "RMAX"),
                    help="window in R of gamma's slope (RMAX 'L': up to the box)")
    ch.add_argument("--mu-pressure", nargs=2, metavar=("PMIN", "PMAX"),
                    help="<P>_g range of the mu fit ('-' for no limit)")
    ch.add_argument("--protocol", choices=("compress", "decompress"),
                    help="the packings to analyse (default the study's first)")
    ch.add_argument("--no-systematics", action="store_true",
                    help="skip the table of one-at-a-time changes")
    rep.set_defaults(func=report_cmd)

    v = ss.add_parser("verify", help="check every file of a store against its manifest",
                      description="Check every file of a store against its manifest (missing,"
                      " byte size, SHA-256, readable, row count); print one line per damaged"
                      " file with the tasks it held; exit 1 if any is damaged. A store"
                      " written before manifests gets one (every file read in full).")
    v.add_argument("dir", help="the store directory")
    v.add_argument("--repair", action="store_true",
                   help="move damaged files to DIR/damaged/ and forget them, so that the"
                   " next `rigidpts study run` computes their tasks again")
    v.add_argument("--json", action="store_true",
                   help="print one JSON object (keys: dir, ok, files, damaged, tasks,"
                   " adopted, manifest, repaired)")
    v.set_defaults(func=verify_cmd)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Dispatch (``rigidpts study`` always has a sub-command)."""
    return int(args.func(args) or 0)


def run_cmd(args: argparse.Namespace) -> int:
    from rigidpts.study.runner import run_study

    if args.workers is not None:
        check_count("--workers", args.workers, what="K")
    if args.max_tasks is not None:
        check_count("--max-tasks", args.max_tasks, what="K")
    check_positive("--max-seconds", args.max_seconds)
    if args.dask is not None:
        from rigidpts.study.backends import check_dask_address

        check_dask_address(args.dask)
    check_output(args.out, "--out", directory=True)
    extra = {"extend": True} if args.extend else {}
    try:
        summary = run_study(args.study, args.out, workers=args.workers, dask=args.dask,
                            progress=not args.no_progress, max_tasks=args.max_tasks,
                            max_seconds=args.max_seconds, **extra)
    except KeyboardInterrupt:
        print("rigidpts: interrupted; finished tasks are stored, rerun to resume",
              file=sys.stderr)
        return 130
    if args.json:
        print_json(summary.to_dict())
    else:
        print(f"# {summary.study}: {summary.tasks_done}/{summary.tasks_total} tasks done "
              f"({summary.tasks_run} now, {summary.tasks_done_before} before), "
              f"{summary.tasks_failed} failed, {summary.seconds:.1f} s on {summary.backend}"
              + (f"; stopped: {summary.stopped}" if summary.stopped else ""))
    return 1 if summary.tasks_failed else 0


def status_cmd(args: argparse.Namespace) -> int:
    from rigidpts.study.runner import study_status

    st = study_status(args.dir)
    if args.json:
        print_json(st)
        return 0
    print(f"# {st['study']} in {st['dir']}: {st['tasks_done']}/{st['tasks_total']} tasks, "
          f"{st['tasks_failed']} failed, {st['rows']} measurement rows")
    rows = [{"table": k, **v} for k, v in st["tables"].items()]
    print_table(rows, ("table", "total", "done", "failed", "rows"))
    if st["runs"]:
        last = st["runs"][-1]
        print(f"# last run {last.get('time')}: {last.get('tasks_run')} tasks in "
              f"{last.get('seconds', 0):.1f} s on {last.get('backend')}"
              + (f" (stopped: {last['stopped']})" if last.get("stopped") else ""))
    return 0


def verify_cmd(args: argparse.Namespace) -> int:
    from rigidpts.study.manifest import verify_store

    res = verify_store(args.dir, repair=args.repair)
    if args.json:
        print_json(res.to_dict())
        return 0 if res.ok else 1
    done = "" if res.written else " (not written: a run holds the store, or it is read-only)"
    note = {"ok": "", "built": f"; built the manifest{done} (the store had none: every file"
            " read in full)", "rebuilt": "; the manifest is unreadable: "
            + ("rebuilt from the files (each read in full)" if res.written else
               "--repair rebuilds it from the files")}[res.manifest]
    print(f"# {res.dir}: {res.files} files checked, {len(res.damaged)} damaged"
          f"{note}" + (f", {res.adopted} added to the manifest"
                       if res.adopted and res.manifest == "ok" else ""))
    for d in res.damaged:
        held = (f"held {d.table} task(s) {', '.join(d.tasks)}" if d.tasks
                else "held no task")
        moved = f"; moved to {', '.join(d.moved_to)}" if d.moved_to else ""
        print(f"DAMAGED {d.path}: {d.problem}; {held}{moved}")
    if res.damaged and res.repaired:
        print(f"# set aside in {args.dir}/damaged/; `rigidpts study run` computes their"
              f" {len(res.tasks)} task(s) again")
    elif res.damaged:
        print(f"# run `rigidpts study verify {args.dir} --repair` (then `rigidpts study"
              " run`) to compute their tasks again")
    return 0 if res.ok else 1


def report_cmd(args: argparse.Namespace) -> int:
    from rigidpts.scaling.report import analyze, report_json, report_markdown, write_report

    check_count("--boot", args.boot, minimum=10, what="a count")
    check_seed("--seed", args.seed)
    if args.figures:
        check_output(args.figures, "--figures", directory=True)
    choices = _choices(args)  # every flag is checked before the store is read
    if _is_ellipse_study(args.dir):
        return _phase_report(args)
    if _is_frictional_study(args.dir):
        return _friction_report(args, choices.max_saturated)
    an = analyze(args.dir, choices=choices, n_boot=args.boot, seed=args.seed,
                 systematics=not args.no_systematics)
    if args.figures:
        paths = write_report(an, args.figures)
        if not args.json:
            print(f"# wrote {len(paths)} files to {args.figures}", file=sys.stderr)
    if args.json:
        print_json(report_json(an))
    else:
        sys.stdout.write(report_markdown(an))
    return 0


def _is_ellipse_study(out: str) -> bool:
    from rigidpts.study.runner import load_study

    return load_study(out).grain_aspect is not None


def _is_frictional_study(out: str) -> bool:
    from rigidpts.study.runner import load_study

    return load_study(out).frictional


def _friction_report(args: argparse.Namespace, max_saturated: float) -> int:
    """A frictional study's report: R0 and q0 against the target pressure per mu and N, nu
    with its bootstrap interval (rigidpts.scaling.friction), not the dphi-keyed analysis.
    Of the analysis choices it takes ``--max-saturated``; the others are refused."""
    from rigidpts.errors import ParameterError
    from rigidpts.scaling.friction import (
        friction_json,
        friction_markdown,
        write_friction_report,
    )

    given = [f"--{k.replace('_', '-')}" for k in ("r0", "x", "average", "bins", "centers",
                                                  "mu_sizes", "mu_pressure", "protocol")
             if getattr(args, k) is not None] + (["--choices paper"]
                                                 if args.choices == "paper" else [])
    if given:
        raise ParameterError(f"{', '.join(given)}: the report of a frictional study fits R0"
                             " against the target pressures per mu (exact R0, every centre);"
                             " of the analysis choices it takes --max-saturated only")
    kw = {"n_boot": args.boot, "seed": args.seed, "max_saturated": max_saturated}
    if args.figures:
        paths = write_friction_report(args.dir, args.figures, **kw)
        if not args.json:
            print(f"# wrote {len(paths)} files to {args.figures}", file=sys.stderr)
    if args.json:
        print_json(friction_json(args.dir, **kw))
    else:
        sys.stdout.write(friction_markdown(args.dir, **kw))
    return 0


def _phase_report(args: argparse.Namespace) -> int:
    """An ellipse study's report: the phase diagram (z, whole-system nullity, R0), not the
    R0-against-P scaling analysis of disks and spheres."""
    from rigidpts.scaling.ellipses import (
        claim_check,
        phase_markdown,
        phase_states,
        write_phase_report,
    )
    from rigidpts.study.runner import load_study

    if args.figures:
        paths = write_phase_report(args.dir, args.figures)
        if not args.json:
            print(f"# wrote {len(paths)} files to {args.figures}", file=sys.stderr)
    states = phase_states(args.dir)
    if args.json:
        print_json({"study": load_study(args.dir).name, "kind": "ellipse phase diagram",
                    **claim_check(states)})
    else:
        sys.stdout.write(phase_markdown(states, load_study(args.dir).name))
    return 0


def _choices(args: argparse.Namespace) -> Any:
    """The :class:`~rigidpts.scaling.choices.Choices` of the report flags."""
    from rigidpts.errors import ParameterError
    from rigidpts.scaling.choices import BASELINE, PAPER_CHOICES

    def number(flag: str, text: str, none: str) -> float | None:
        if text == none:
            return None
        try:
            return float(text)
        except ValueError:
            raise ParameterError(f"{flag}: expected a number or {none!r}, got {text!r}"
                                 ) from None

    ch = PAPER_CHOICES if args.choices == "paper" else BASELINE
    kw: dict[str, Any] = {k: getattr(args, k) for k in ("r0", "x", "average", "bins",
                                                         "max_saturated", "centers",
                                                         "protocol")
                          if getattr(args, k) is not None}
    if args.mu_sizes:
        kw["mu_sizes"] = (number("--mu-sizes", args.mu_sizes[0], "-") or 0.0,
                          number("--mu-sizes", args.mu_sizes[1], "L"))
    if args.mu_pressure:
        kw["mu_pressure"] = tuple(number("--mu-pressure", t, "-") for t in args.mu_pressure)
    return ch.changed(**kw)
