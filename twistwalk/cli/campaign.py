"""``twistwalk campaign``: robustness campaigns on Dask, stored, resumable, reported."""

from __future__ import annotations

import argparse
import sys


def _add_campaign(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "campaign",
        help="robustness campaign: many walks on Dask, stored, resumable, reported",
        description=(
            "Run every scenario of SPEC (a TOML file or a preset: smoke, push-map, initial-error, "
            "model-uncertainty, friction, transfer, parasitic, push-map-mujoco) with every "
            "controller it names, in the engine it names (axis engine), on a Dask "
            "LocalCluster (one worker process per core) or an "
            "existing scheduler. Each finished run is committed to DIR/results.sqlite before it "
            "is counted; the same command resumes an interrupted campaign. Writes "
            "DIR/results.csv, DIR/report.md, DIR/report.json and the figures. "
            "'twistwalk campaign --report DIR' redraws the report from the store."
        ),
    )
    p.add_argument(
        "spec", nargs="?", default=None, metavar="SPEC", help="TOML spec file or preset name"
    )
    p.add_argument(
        "--out", default=None, metavar="DIR", help="campaign directory (default runs/<spec name>)"
    )
    p.add_argument(
        "--workers",
        default=None,
        metavar="N",
        help="worker processes of the LocalCluster (default: the number of cores)",
    )
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="use an existing Dask scheduler (tcp://HOST:PORT) instead",
    )
    p.add_argument(
        "--new",
        action="store_true",
        help="DIR holds another spec: keep it as results.sqlite.<hash>, start anew",
    )
    p.add_argument(
        "--report",
        default=None,
        metavar="DIR",
        help="only redraw the report of the campaign stored in DIR",
    )
    p.add_argument("--no-figures", action="store_true", help="report without figures")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(func=_cmd_campaign)


def _cmd_campaign(args: argparse.Namespace) -> int:
    import json
    import signal
    import threading
    from pathlib import Path

    from twistwalk.campaign import CampaignError, CampaignInterrupted, load_spec, run_campaign
    from twistwalk.campaign.report import write_report
    from twistwalk.errors import ParameterError

    if (args.spec is None) == (args.report is None):
        raise ParameterError("'twistwalk campaign' needs exactly one of SPEC or --report DIR")
    if args.report is not None:
        paths = write_report(args.report, figures=not args.no_figures)
        print(
            json.dumps({k: str(v) for k, v in paths.items()})
            if args.json
            else f"wrote {', '.join(sorted(paths))} to {args.report}"
        )
        return 0
    workers = None
    if args.workers is not None:
        if not args.workers.isdigit() or int(args.workers) < 1:
            raise ParameterError(f"--workers {args.workers!r} must be a whole number >= 1")
        workers = int(args.workers)
    spec = load_spec(args.spec)
    out = Path(args.out) if args.out is not None else Path("runs") / spec.name
    main_module = sys.modules["__main__"]
    if getattr(main_module, "__spec__", None) is None and hasattr(main_module, "__file__"):
        # The worker processes are spawned: each re-imports the main module. A console
        # script without an ``if __name__ == "__main__"`` guard would start the campaign
        # again in every worker; have them import this (guarded) module instead.
        import importlib.util

        main_module.__spec__ = importlib.util.find_spec("twistwalk.cli")

    def _terminate(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _terminate) if main_thread else None
    try:
        summary = run_campaign(
            spec,
            out,
            workers=workers,
            scheduler=args.scheduler,
            new=args.new,
            stream=None if args.quiet else sys.stderr,
        )
    except CampaignInterrupted as exc:
        print(f"twistwalk: {exc}", file=sys.stderr)
        return 130
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous)
    paths = write_report(out, figures=not args.no_figures)
    d = summary.to_dict()
    d["files"] = sorted(paths)
    if args.json:
        print(json.dumps(d, allow_nan=False))
    else:
        print(
            f"campaign {spec.name} ({spec.spec_hash}): {summary.stored} of {summary.total} runs "
            f"stored ({summary.new_rows} new, {summary.skipped} resumed, {summary.errors} "
            f"error rows), {summary.workers} workers, {summary.wall_time_s:.1f} s"
            + ("" if summary.runs_per_s is None else f" ({summary.runs_per_s:.2f} runs/s)")
            + "; wrote "
            f"{', '.join(sorted(paths))} to {out}"
        )
    if summary.unfinished:
        rid, why = summary.unfinished[0]
        raise CampaignError(
            f"{len(summary.unfinished)} runs did not finish (first: {rid}: "
            f"{why}); their rows are not stored: run the same command to resume"
        )
    return 0
