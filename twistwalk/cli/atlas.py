"""``twistwalk atlas``: optimal gaits on a grid of speed x step time (or step length)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from twistwalk.errors import TwistwalkError


def _add_atlas(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "atlas",
        help="optimal gaits on a grid of speed x step time (or step length)",
        description=(
            "Solve the gait problem on a grid of speeds x step times (or step lengths) by "
            "continuation (each cell warm-started from a solved neighbour, the plain guess "
            "when that fails), verify every gait against Pinocchio and write one reference "
            "file per cell, the index DIR/atlas.json and figures. Resumable: a finished cell "
            "is not solved again. --walk DIR walks every verified gait of an atlas instead. "
            "--robot rabbit: RABBIT's HZD gaits on speeds x --step-lengths (default 0.4:0.6:3 x "
            "0.35:0.45:3 at 20 intervals, into atlas-rabbit; about 15 s of CPU a cell), each "
            "verified by a separate integration (periodic, |lambda| < 1); reads --speeds, "
            "--step-lengths, --intervals, --out, --new, --no-figures, --json."
        ),
    )
    p.add_argument(
        "--speeds",
        default=None,
        metavar="A:B:N|V,V,...",
        help="speeds in m/s, START:STOP:COUNT or a list (default 0.3:0.7:5)",
    )
    axis = p.add_mutually_exclusive_group()
    axis.add_argument(
        "--step-times",
        dest="step_times",
        default=None,
        metavar="A:B:N|T,T,...",
        help="step times in s (default 0.45:0.61:3)",
    )
    axis.add_argument(
        "--step-lengths",
        dest="step_lengths",
        default=None,
        metavar="A:B:N|L,L,...",
        help="step lengths in m instead of step times",
    )
    p.add_argument(
        "--intervals",
        type=int,
        default=None,
        help="collocation intervals of every gait (default 20)",
    )
    p.add_argument("--out", default="atlas", metavar="DIR", help="atlas directory (atlas)")
    p.add_argument(
        "--new",
        action="store_true",
        help="delete an atlas of another grid or options in DIR and start again",
    )
    p.add_argument(
        "--compare-cold",
        dest="compare_cold",
        type=int,
        default=3,
        metavar="K",
        help="also solve K warm-started cells cold, for the comparison (default 3)",
    )
    p.add_argument(
        "--primal-warm-start",
        dest="primal",
        action="store_true",
        help="warm-start from the neighbour's motion only, not its IPOPT multipliers",
    )
    p.add_argument("--no-figures", action="store_true", help="write no figures")
    p.add_argument(
        "--walk",
        default=None,
        metavar="DIR",
        help="walk every verified gait of the atlas in DIR 8 steps with the push "
        "(default controller) and write DIR/walking.md; builds nothing",
    )
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(func=_cmd_atlas)


def _cmd_atlas(args: argparse.Namespace) -> int:
    import json

    from twistwalk.atlas import AtlasGrid, build_atlas, cold_comparison, parse_values
    from twistwalk.atlas.grid import DEFAULT_SPEEDS, DEFAULT_STEP_TIMES
    from twistwalk.atlas.report import atlas_summary, cell_line, summary_text
    from twistwalk.errors import ParameterError
    from twistwalk.gaitopt import GaitOptions
    from twistwalk.model import load_biped

    if args.walk is not None:
        given = [
            f
            for f in ("speeds", "step_times", "step_lengths", "intervals")
            if getattr(args, f) is not None
        ]
        if given or args.new:
            flags = ", ".join("--" + g.replace("_", "-") for g in given) or "--new"
            raise ParameterError(f"--walk DIR walks an existing atlas; it does not go with {flags}")
        return _atlas_walk(args.walk, args.json)
    if args.compare_cold < 0:
        raise ParameterError(f"--compare-cold {args.compare_cold} must be >= 0")
    axis = "step_length" if args.step_lengths is not None else "step_time"
    flag, text = (
        ("--step-lengths", args.step_lengths)
        if axis == "step_length"
        else ("--step-times", args.step_times or DEFAULT_STEP_TIMES)
    )
    base = GaitOptions() if args.intervals is None else GaitOptions(intervals=args.intervals)
    grid = AtlasGrid(
        parse_values("--speeds", args.speeds or DEFAULT_SPEEDS),
        axis,
        parse_values(flag, text),
        base,
    )
    biped = load_biped()
    err = sys.stderr
    total = grid.shape[0] * grid.shape[1]

    def report(e: dict) -> None:
        print("  " + cell_line(e), file=err, flush=True)

    print(
        f"twistwalk atlas: {grid.shape[0]} speeds x {grid.shape[1]} {axis.replace('_', ' ')}s "
        f"= {total} cells, {grid.base.intervals} intervals, in {args.out}",
        file=err,
        flush=True,
    )
    try:
        index = build_atlas(
            grid, args.out, new=args.new, biped=biped, on_cell=report, dual=not args.primal
        )
        if args.compare_cold:
            index = cold_comparison(args.out, args.compare_cold, biped)
    except KeyboardInterrupt:
        print(
            f"twistwalk atlas: interrupted; the finished cells are kept in "
            f"{args.out}/atlas.json: run the same command to resume",
            file=err,
        )
        return 130
    figures = []
    if not args.no_figures:
        from twistwalk.atlas.plots import plot_atlas

        figures = [str(f) for f in plot_atlas(index, args.out, biped)]
    summary = atlas_summary(index)
    summary["figures"] = figures
    if args.json:
        print(json.dumps(summary, allow_nan=False))
    else:
        print(summary_text(summary))
        print(f"wrote       {args.out}/atlas.json" + "".join(f", {f}" for f in figures))
    return 0


def _atlas_walk(atlas_dir: str, as_json: bool) -> int:
    import json

    from twistwalk.atlas.walk import walk_atlas

    def report(r: dict) -> None:
        print(
            f"  {r['cell']}: {'FELL at step ' + str(r['fall_step']) if r['fell'] else 'walked'}"
            f", settling max {r['tolerance_settling_max_s']}, {r['wall_time_s']:.1f} s",
            file=sys.stderr,
            flush=True,
        )

    rows = walk_atlas(atlas_dir, on_row=report)
    if as_json:
        print(json.dumps(rows, allow_nan=False))
    else:
        print(
            f"{len(rows)} gaits walked, {sum(r['fell'] for r in rows)} fell; "
            f"table in {atlas_dir}/walking.md"
        )
    return 0


#: Where ``atlas --robot rabbit`` writes when ``--out`` is not given.
RABBIT_ATLAS_OUT = "atlas-rabbit"


def atlas_rabbit(args: argparse.Namespace) -> int:
    """``twistwalk atlas --robot rabbit``: HZD gaits on a speed x step-length grid.

    Reads ``--speeds``, ``--step-lengths`` (RABBIT's second axis; the step time is
    L / v), ``--intervals``, ``--out`` (default ``atlas-rabbit``), ``--new``,
    ``--no-figures`` and ``--json``. Every cell is checked (the grid's problems)
    and the directory too (a directory, no atlas of another grid or robot there)
    before the first solve.
    """
    import json
    from dataclasses import replace

    from twistwalk.atlas import parse_values
    from twistwalk.cli.robots import flags_given
    from twistwalk.hzd import atlas as hzd_atlas
    from twistwalk.hzd.gait import HzdProblem
    from twistwalk.output_paths import check_output_file

    out = args.out if "out" in flags_given(args) else RABBIT_ATLAS_OUT
    intervals = hzd_atlas.DEFAULT_INTERVALS if args.intervals is None else args.intervals
    try:
        base = replace(HzdProblem(), intervals=intervals)
    except TwistwalkError as exc:
        raise type(exc)(f"--intervals {args.intervals}: {exc}") from None
    speeds = parse_values("--speeds", args.speeds or hzd_atlas.DEFAULT_SPEEDS)
    lengths = parse_values("--step-lengths", args.step_lengths or hzd_atlas.DEFAULT_STEP_LENGTHS)
    for flag, field, values in (("--speeds", "speed_m_s", speeds),
                                ("--step-lengths", "step_length_m", lengths)):  # fmt: skip
        for value in values:  # each value's problem checks it (e.g. a step of 1.2 m or more)
            try:
                replace(base, **{field: value})
            except TwistwalkError as exc:
                raise type(exc)(f"{flag} {value:g}: {exc}") from None
    grid = hzd_atlas.HzdAtlasGrid(speeds, lengths, base)
    check_output_file(Path(out) / "atlas.json", "--out")
    n, m = grid.shape
    print(f"twistwalk atlas --robot rabbit: {n} speeds x {m} step lengths = {n * m} cells, "
          f"{intervals} intervals, in {out} (about 15 s of CPU a cell at 20 intervals)",
          file=sys.stderr, flush=True)  # fmt: skip

    def report(e: dict) -> None:
        what = e["status"] if e["status"] == "ok" else f"{e['status'].upper()}: {e['reason']}"
        start = e["start"] + (f" from {e['warm_from']}" if e["start"] == "warm" else "")
        j = "" if e.get("J") is None else f", J = {e['J']:.1f}, |lambda| = " \
            f"{abs(e['poincare_eigenvalue']):.3f}"  # fmt: skip
        print(f"  {e['name']}: {what}, {start}, {e['wall_time_s']:.1f} s{j}", file=sys.stderr,
              flush=True)  # fmt: skip

    try:
        index = hzd_atlas.build_rabbit_atlas(grid, out, new=args.new, on_cell=report)
    except KeyboardInterrupt:
        print(f"twistwalk atlas: interrupted; the finished cells are kept in {out}/atlas.json: "
              "run the same command to resume", file=sys.stderr)  # fmt: skip
        return 130
    figures = [] if args.no_figures else [str(f) for f in hzd_atlas.plot_rabbit_atlas(index, out)]
    summary = hzd_atlas.rabbit_summary(index)
    summary["figures"] = figures
    if args.json:
        print(json.dumps(summary, allow_nan=False))
    else:
        print(f"cells       {summary['ok']}/{summary['cells']} solved and verified, "
              f"{summary['warm']} warm, {summary['cold']} cold, {summary['warm_fallbacks']} "
              f"warm starts fell back to the plain guess; "
              f"{summary['wall_time_total_s']:.1f} s")  # fmt: skip
        for f in summary["not_ok"]:
            print(f"not ok      {f['cell']}: {f['status']}: {f['reason']}")
        print(f"wrote       {out}/atlas.json" + "".join(f", {f}" for f in figures))
    return 0
