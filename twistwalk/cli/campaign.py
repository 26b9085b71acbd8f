"""``twistwalk campaign``: robustness campaigns on Dask, stored, resumable, reported."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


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
            "'twistwalk campaign --report DIR' redraws the report from the store. "
            "--robot rabbit: RABBIT's kinds (push-map: 42 runs of 3 steps, about 3 min on 2 "
            "free cores at 1-1.5 s per walked step; smoke: 2 one-step runs) on its hybrid "
            "engine, every run walking one HZD gait (--reference)."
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
    p.add_argument(
        "--reference",
        default=None,
        metavar="GAIT",
        help="--robot rabbit: the HZD gait every run walks (an .npz of 'optimize --robot "
        "rabbit'); default: DIR/gait.npz, else the default gait designed once (about 40 s)",
    )
    p.add_argument("--no-figures", action="store_true", help="report without figures")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(func=_cmd_campaign)


def _cmd_campaign(args: argparse.Namespace) -> int:
    """``twistwalk campaign`` for biped7 (walking its default reference)."""
    from twistwalk.errors import ParameterError

    if args.reference is not None:
        raise ParameterError(
            "campaign --reference: biped7's campaigns walk its default reference; --reference "
            "is the HZD gait of --robot rabbit"
        )
    return _campaign(args, "biped7")


def campaign_rabbit(args: argparse.Namespace) -> int:
    """``twistwalk campaign --robot rabbit``: RABBIT's kinds on its hybrid engine.

    The spec is one of RABBIT's kinds (``push-map``, ``smoke``) or a TOML file of
    robot rabbit; biped7's other kinds are refused in one line. Every run walks one
    gait (``--reference``, else ``DIR/gait.npz``, else the default gait, designed
    once), kept in ``DIR/gait.npz``; its digest is part of the spec hash.
    """
    return _campaign(args, "rabbit")


def _campaign(args: argparse.Namespace, robot: str) -> int:
    import json

    from twistwalk.campaign import CampaignError, load_spec
    from twistwalk.campaign.report import write_report
    from twistwalk.errors import ParameterError

    if (args.spec is None) == (args.report is None):
        raise ParameterError("'twistwalk campaign' needs exactly one of SPEC or --report DIR")
    if args.report is not None:
        if args.reference is not None:
            raise ParameterError("campaign --report DIR redraws a stored campaign; it does not "
                                 "go with --reference")  # fmt: skip
        paths = write_report(args.report, figures=not args.no_figures, robot=robot)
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
    spec = load_spec(args.spec, robot)
    out = Path(args.out) if args.out is not None else Path("runs") / spec.name
    if robot != "biped7":
        spec = _with_gait(spec, out, args)
    summary = _run_guarded(spec, out, workers, args)
    if summary is None:
        return 130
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


def _with_gait(spec: object, out: Path, args: argparse.Namespace) -> object:
    """Return the RABBIT spec with its gait: checked, loaded or designed, then kept in DIR/gait.npz.

    Everything that can be refused is checked before the gait is designed: ``--out``
    (a directory, writable) and a store of another spec there (without ``--new``).
    """
    import os
    from dataclasses import replace

    from twistwalk.campaign.errors import SpecMismatchError
    from twistwalk.campaign.store import peek_store
    from twistwalk.errors import ReferenceFileError
    from twistwalk.hzd.campaign import GAIT_NAME, default_gait, gait_digest, save_gait
    from twistwalk.hzd.design import HzdGait
    from twistwalk.output_paths import check_output_file

    kept = out / GAIT_NAME
    check_output_file(kept, "--out")
    source = Path(args.reference) if args.reference is not None else kept
    if source.is_file():
        try:
            gait = HzdGait.load(source)
        except ReferenceFileError as exc:
            flag = "--reference" if args.reference is not None else f"{kept} (kept by --out)"
            raise ReferenceFileError(
                f"{flag}: {exc}; give a gait written by 'twistwalk optimize --robot rabbit "
                "--out FILE'"
            ) from None
    elif args.reference is not None:
        raise ReferenceFileError(
            f"--reference {args.reference!r} does not exist; give a gait written by "
            "'twistwalk optimize --robot rabbit --out FILE'"
        )
    else:
        stored, _ = peek_store(out)
        if stored is not None and not args.new:
            raise SpecMismatchError(
                f"--out {str(out)!r} holds a campaign store but no {GAIT_NAME}: give its gait "
                "with --reference GAIT, or --new to start over"
            )
        if not args.quiet:
            print("twistwalk campaign --robot rabbit: designing the default HZD gait (about "
                  "40 s) ...", file=sys.stderr, flush=True)  # fmt: skip
        gait = default_gait()
    spec = replace(spec, gait=gait)
    stored, _ = peek_store(out)
    if stored not in (None, spec.spec_hash) and not args.new:
        raise SpecMismatchError(
            f"--out {str(out)!r} holds another campaign (spec hash {stored}, not "
            f"{spec.spec_hash}: another spec or gait); use the same spec and gait to resume, "
            "another --out, or --new to start over"
        )
    if _kept_digest(kept) != gait_digest(gait):
        if kept.is_file() and stored not in (None, spec.spec_hash):  # --new: kept beside
            os.replace(kept, kept.with_name(f"{GAIT_NAME}.{stored}"))  # results.sqlite.<hash>
        save_gait(gait, kept)
    return spec


def _kept_digest(path: Path) -> str | None:
    """Return the digest of the gait kept in ``path`` (None: none there, or unreadable)."""
    from twistwalk.errors import ReferenceFileError
    from twistwalk.hzd.campaign import gait_digest
    from twistwalk.hzd.design import HzdGait

    try:
        return gait_digest(HzdGait.load(path)) if path.is_file() else None
    except ReferenceFileError:
        return None


def _run_guarded(spec: object, out: Path, workers: int | None, args: argparse.Namespace):
    """Run the campaign with SIGTERM as Ctrl-C; None when it was interrupted (said on stderr)."""
    import signal
    import threading

    from twistwalk.campaign import CampaignInterrupted, run_campaign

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
        return run_campaign(
            spec,
            out,
            workers=workers,
            scheduler=args.scheduler,
            new=args.new,
            stream=None if args.quiet else sys.stderr,
        )
    except CampaignInterrupted as exc:
        print(f"twistwalk: {exc}", file=sys.stderr)
        return None
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous)
