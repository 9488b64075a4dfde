"""``python -m landsim campaign``: the verb's arguments and what each mode does.

    campaign SPEC [--out DIR] [--workers N] [--backend local|ray] [--address ADDR] [--resume] [--fail-under RATE]
    campaign SPEC --search N [--out DIR] [--workers N] [--backend ...]
    campaign --report DIR          write the report of a campaign folder again
    campaign --compare A B [--out DIR]
    campaign --schema              print the spec schema

Exit status: 0 when done, 1 when ``--fail-under`` is given and the success
rate is below it, 2 for bad input (nothing is written), 130 / 143 when
interrupted by Ctrl-C / SIGTERM (the rows that arrived are on disk; the
message gives the ``--resume`` command).
"""

from __future__ import annotations

import json
import shlex
import sys
from pathlib import Path
from types import SimpleNamespace

from landsim.fileio import folder_problem, new_run_folder

__all__ = ["add_arguments", "main"]


def add_arguments(p) -> None:
    p.add_argument("spec", nargs="?", help="campaign spec: an example name in campaigns/ (e.g. quick) or a .toml path")
    p.add_argument("--out", default=None, help="output folder (default: a new folder under ./landsim-runs/)")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: all cores; Ray: the cluster's CPUs)")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local: a process pool on this machine (default); ray: Ray tasks (pip install 'landsim[cluster]')")
    p.add_argument("--address", default=None, help="with --backend ray: the cluster to join (e.g. auto, ray://host:10001); "
                                                    "default: start a local Ray instance")
    p.add_argument("--resume", action="store_true", help="continue the campaign in --out: fly only the missing episodes")
    p.add_argument("--fail-under", type=float, default=None, metavar="RATE",
                   help="exit 1 when the success rate (spec bounds) is below RATE (0..1), e.g. for CI")
    p.add_argument("--search", type=int, default=None, metavar="N",
                   help="failure search instead of the design: N optimiser trials over the envelope, next to N uniform draws")
    p.add_argument("--report", default=None, metavar="DIR", help="write the report of the campaign in DIR again, and stop")
    p.add_argument("--schema", action="store_true", help="print the campaign spec schema (a Markdown table) and stop")
    p.add_argument("--compare", nargs=2, default=None, metavar=("A", "B"),
                   help="compare two campaign folders flown on the same episodes (paired statistics)")


#: exit status for bad input (as the rest of the command line)
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


def _fail(message: str) -> int:
    print(f"landsim: error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def main(args) -> int:
    """Run the verb (``args`` from :func:`add_arguments`'s parser); returns the exit status."""
    if args.schema:
        from landsim.campaign.spec import schema_text

        print(schema_text())
        return 0
    modes = sum(x is not None for x in (args.report, args.compare)) + (args.spec is not None)
    if modes != 1:
        return _fail("give a campaign SPEC, or --report DIR, or --compare A B (one of them), "
                     "e.g. `python -m landsim campaign quick`")
    if args.compare:
        return _compare(args)
    if args.report:
        return _rereport(args)

    from landsim.campaign.spec import CampaignSpecError, load_spec

    try:
        spec = load_spec(args.spec)
    except CampaignSpecError as exc:
        return _fail(str(exc))
    if args.workers is not None and args.workers < 1:
        return _fail(f"--workers {args.workers}: give a positive number of worker processes")
    if args.fail_under is not None and not 0.0 <= args.fail_under <= 1.0:
        return _fail(f"--fail-under {args.fail_under}: give a success rate between 0 and 1")
    if args.address and args.backend != "ray":
        return _fail("--address is for --backend ray")
    if args.backend == "ray":
        try:
            import ray  # noqa: F401
        except ImportError:
            return _fail("--backend ray needs Ray: pip install 'landsim[cluster]' (or pip install ray)")
    out = Path(args.out) if args.out else new_run_folder(f"{'search' if args.search else 'campaign'}-{spec.name}")
    problem = folder_problem(out)
    if problem:
        return _fail(f"--out {out}: {problem}")
    if args.search is not None:
        return _search(args, spec, out)

    from landsim.campaign.report import format_summary
    from landsim.campaign.run import run_campaign
    from landsim.campaign.store import CampaignExistsError

    print(f"campaign {spec.name!r}: {spec.episode_count()} episodes on the {spec.loop} loop, controller "
          f"{Path(spec.controller).name}, backend {args.backend}; results in {out}/", flush=True)
    try:
        result = run_campaign(spec, out, workers=args.workers, backend=args.backend, address=args.address,
                              resume=args.resume)
    except CampaignExistsError as exc:
        return _fail(str(exc))
    except BaseException as exc:
        if isinstance(exc, Exception):
            raise
        # Ctrl-C, or the command line's SIGTERM exception (which its main turns into 143)
        resume = shlex.join(["python", "-m", "landsim", "campaign", args.spec, "--out", str(out), "--resume"])
        print(f"landsim: campaign interrupted; the episodes flown so far are in {out}/. Resume with:\n  {resume}",
              file=sys.stderr)
        if isinstance(exc, KeyboardInterrupt):
            return EXIT_INTERRUPTED
        raise

    summary = json.loads((out / "summary.json").read_text())
    print(format_summary(summary))
    print(f"  {result.flown_now} episodes flown in {result.wall_s:.1f} s"
          + (f" ({result.skipped} already done)" if result.skipped else "") + f"; report: {out / 'report.md'}")
    if args.fail_under is not None:
        rate = summary["overall"]["success_rate"]
        if rate is None or rate < args.fail_under:
            print(f"landsim: success rate {rate} is below --fail-under {args.fail_under}", file=sys.stderr)
            return 1
    return 0


def _search(args, spec, out: Path) -> int:
    from landsim.campaign.search import format_search, search_failures

    if args.search < 2:
        return _fail(f"--search {args.search}: give at least 2 trials")
    if args.resume:
        return _fail("--resume is for a campaign, not for --search")
    try:
        result = search_failures(spec, args.search, out, workers=args.workers, backend=args.backend,
                                 address=args.address)
    except ValueError as exc:
        return _fail(str(exc))
    print(format_search(result))
    return 0


def _rereport(args) -> int:
    from landsim.campaign.report import format_summary, write_report
    from landsim.campaign.spec import CampaignSpecError
    from landsim.campaign.store import folder_spec, read_meta, read_results

    folder = Path(args.report)
    if not (folder / "campaign.json").is_file():
        return _fail(f"--report {folder}: not a campaign folder (no campaign.json)")
    try:
        spec = folder_spec(folder)
        table = read_results(folder)
    except (CampaignSpecError, OSError) as exc:
        return _fail(f"--report {folder}: {exc}")
    last = read_meta(folder).get("last_run")  # the run that flew it: wall time, backend
    print(format_summary(write_report(spec, folder, table, run=SimpleNamespace(**last) if last else None)))
    return 0


def _compare(args) -> int:
    from landsim.campaign.compare import compare_campaigns, format_comparison

    a, b = (Path(x) for x in args.compare)
    for folder in (a, b):
        if not (folder / "campaign.json").is_file():
            return _fail(f"--compare {folder}: not a campaign folder (no campaign.json)")
    out = Path(args.out) if args.out else None
    if out is not None:
        problem = folder_problem(out)
        if problem:
            return _fail(f"--out {out}: {problem}")
    try:
        result = compare_campaigns(a, b, out=out)
    except (ValueError, FileNotFoundError) as exc:
        return _fail(str(exc))
    print(format_comparison(result))
    return 0
