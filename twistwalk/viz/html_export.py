"""Self-contained static HTML of an animated walk (meshcat's ``static_html``).

The file embeds meshcat's viewer (three.js, ~0.85 MB of JavaScript) and every
scene command as a base64 ``data:`` URL, so it opens from disk with no server
and no network; the browser's animation controls work as in the live view.
"""

from __future__ import annotations

import html
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from twistwalk.errors import ParameterError
from twistwalk.viz.motion import DEFAULT_FPS, WalkMotion
from twistwalk.viz.scene import SceneInfo
from twistwalk.viz.view import MeshcatView

if TYPE_CHECKING:  # pragma: no cover
    from twistwalk.model.biped import Biped


@dataclass(frozen=True)
class HtmlExport:
    """Result of :func:`export_html`.

    Attributes
    ----------
    path : Path
        The HTML file written.
    size_bytes : int
        Its size.
    seconds : float
        Wall time to write it: server start, scene, animation, HTML, file.
    scene : SceneInfo
        What the scene contains.
    """

    path: Path
    size_bytes: int
    seconds: float
    scene: SceneInfo


def export_html(
    motion: WalkMotion | Any,
    out_path: str | os.PathLike[str],
    biped: Biped | None = None,
    fps: float = DEFAULT_FPS,
    speed: float = 1.0,
    title: str | None = None,
) -> HtmlExport:
    """Write the animated scene of ``motion`` to a self-contained HTML file.

    A meshcat server is started for the time of the export (meshcat builds the
    static HTML from the scene it holds) and stopped before returning.

    Parameters
    ----------
    motion : WalkMotion, ShownRun or sequence of ShownRun
        The walk, or the runs to show side by side (see
        :func:`~twistwalk.viz.scene.build_scene`).
    out_path : path-like
        The HTML file to write; its directory must exist.
    biped : Biped, optional
        The robot (default: the bundled URDF).
    fps, speed : float
        Display frame rate and playback speed of the animation.
    title : str, optional
        Page title (default: ``twistwalk: <motion source>``, or the run names).

    The page shows, over the scene, each run's time, step and push and, from the
    frame where it fell, ``FELL at t = ... s (reason)``
    (:mod:`twistwalk.viz.overlay`).

    Raises
    ------
    ParameterError
        If the output directory does not exist or the file cannot be written.
    """
    out = Path(out_path)
    if not out.parent.is_dir():
        raise ParameterError(f"--html {str(out)!r}: directory {str(out.parent)!r} does not exist")
    t0 = time.perf_counter()
    with MeshcatView() as view:
        scene = view.show(motion, biped, fps=fps, speed=speed, play=True)
        page = view.static_html()
    if title is None:
        title = (
            f"twistwalk: {motion.source}"
            if isinstance(motion, WalkMotion)
            else ("twistwalk: " + ", ".join(scene.run_names))
        )
    page_title = html.escape(title)
    page = page.replace("<title>MeshCat</title>", f"<title>{page_title}</title>", 1)
    data = page.encode("utf-8")
    try:
        out.write_bytes(data)
    except OSError as exc:
        raise ParameterError(f"--html {str(out)!r}: cannot write the file: {exc}") from None
    return HtmlExport(path=out, size_bytes=len(data), seconds=time.perf_counter() - t0, scene=scene)


__all__ = ["HtmlExport", "export_html"]
