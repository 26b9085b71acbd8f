"""``twistwalk view``: the 3-D viewer of a gait or a run."""

from __future__ import annotations

import argparse

from twistwalk.cli.common import EPILOG


def _add_view(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "view",
        epilog=EPILOG,
        help="3D view of runs or a reference in Meshcat",
        description=(
            "Play a run (or a reference gait, one step repeated with alternating legs) in "
            "Meshcat: the robot, the ground, the footprints of each step, the hip push as "
            "a labelled arrow, and the time, step, push and fall of the run written over the "
            "scene. DIR is a run directory (holding run.npz) or a directory whose "
            "subdirectories are runs: these are shown side by side, each labelled, or only "
            "the one named by --run. Starts a Meshcat server on 127.0.0.1 (or --host), "
            "prints its URL and serves until Ctrl-C (the next free port is taken if the "
            "default one is in use); with --html, writes a self-contained HTML file of the "
            "animated scene instead and exits."
        ),
    )
    p.add_argument(
        "run_dir",
        nargs="?",
        default=None,
        metavar="DIR",
        help="directory written by 'twistwalk simulate --out': a run (holds run.npz) or "
        "runs in subdirectories",
    )
    p.add_argument(
        "--run",
        default=None,
        metavar="NAME",
        help="show only the run in the subdirectory NAME of DIR (default: every run)",
    )
    p.add_argument(
        "--reference",
        default=None,
        metavar="FILE",
        help="reference gait file (from 'twistwalk optimize') instead of a run",
    )
    p.add_argument(
        "--steps",
        type=int,
        default=8,
        metavar="N",
        help="steps shown with --reference (default 8)",
    )
    p.add_argument(
        "--html",
        default=None,
        metavar="OUT.html",
        help="write a self-contained static HTML of the animated scene and exit",
    )
    p.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help="playback speed: motion seconds per display second (default 1.0)",
    )
    p.add_argument(
        "--fps",
        type=float,
        default=30.0,
        help="display frames per second of the animation (default 30)",
    )
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="address the viewer's web server listens on (default 127.0.0.1: this machine "
        "only; 0.0.0.0 for every interface)",
    )
    p.add_argument(
        "--no-open",
        dest="no_open",
        action="store_true",
        help="do not open the viewer in a web browser",
    )
    p.set_defaults(func=_cmd_view)


def _view_subject(args: argparse.Namespace, biped: object) -> tuple[object, str, list[str]]:
    """Return what ``view`` shows: (motion or runs, description, fall lines)."""
    from twistwalk.errors import ParameterError
    from twistwalk.viz import fall_banner, load_reference_walk, load_shown_run, select_runs

    if args.reference is not None:
        if args.run is not None:
            raise ParameterError("--run NAME selects a run of DIR; it does not go with --reference")
        motion = load_reference_walk(args.reference, args.steps, biped)
        return motion, f"reference {args.reference} ({args.steps} steps)", []
    found = select_runs(args.run_dir, args.run)
    runs = [load_shown_run(path, name, biped) for name, path in found]
    falls = [f"{r.name}: {fall_banner(r.fall_time_s, r.fall_reason)}" for r in runs if r.fell]
    if len(runs) == 1:
        return runs[0], f"run {found[0][1]}", falls
    names = ", ".join(r.name for r in runs)
    return runs, f"{len(runs)} runs of {args.run_dir} side by side ({names})", falls


def _cmd_view(args: argparse.Namespace) -> int:
    from twistwalk.errors import ParameterError
    from twistwalk.model import load_biped
    from twistwalk.viz import MeshcatView, export_html

    if (args.run_dir is None) == (args.reference is None):
        raise ParameterError("'twistwalk view' needs exactly one of DIR or --reference FILE")
    if args.steps < 1:
        raise ParameterError(f"--steps {args.steps} must be >= 1")
    for name in ("speed", "fps"):
        if not getattr(args, name) > 0:
            raise ParameterError(f"--{name} {getattr(args, name)} must be > 0")
    biped = load_biped()
    subject, what, falls = _view_subject(args, biped)
    if args.html is not None:
        res = export_html(subject, args.html, biped, fps=args.fps, speed=args.speed)
        print(
            f"wrote {res.path}: {what}, {res.scene.n_frames} frames at {args.fps:g} fps, "
            f"{res.size_bytes / 1e6:.2f} MB in {res.seconds:.1f} s",
            flush=True,
        )
        for line in falls:
            print(line, flush=True)
        return 0

    with MeshcatView(host=args.host) as view:
        for port in view.server.skipped_web_ports:
            print(f"port {port} is in use; trying the next one", flush=True)
        scene = view.show(subject, biped, fps=args.fps, speed=args.speed)
        print(
            f"{what}: {scene.n_frames} frames, {scene.animation_duration_s:.2f} s at "
            f"speed {args.speed:g}",
            flush=True,
        )
        for line in falls:
            print(line, flush=True)
        serve_until_stopped(view, open_browser=not args.no_open)
    return 0


def serve_until_stopped(view: object, open_browser: bool) -> None:
    """Print the viewer's URL (open it), then serve until Ctrl-C or SIGTERM.

    Raises :class:`~twistwalk.viz.ViewerServerError` if the meshcat server dies.
    """
    import signal
    import threading
    import time
    import webbrowser

    from twistwalk.viz import ViewerServerError

    print(f"Meshcat viewer: {view.url}", flush=True)  # type: ignore[attr-defined]
    if open_browser:
        webbrowser.open(view.url, new=2)  # type: ignore[attr-defined]

    def _interrupt(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _interrupt) if main_thread else None
    server = view.server  # type: ignore[attr-defined]
    try:
        # said inside the try: a Ctrl-C right after the line is caught like any other
        print("serving; press Ctrl-C to stop", flush=True)
        while server.alive():
            time.sleep(0.2)
        raise ViewerServerError(
            f"the meshcat server exited unexpectedly (code {server.process.poll()})"
        )
    except KeyboardInterrupt:
        print("stopped", flush=True)
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous)
