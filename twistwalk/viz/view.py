"""The :class:`MeshcatView` API: a meshcat server with a connected visualizer.

``with MeshcatView() as view: view.show(motion)`` starts the server
(:mod:`twistwalk.viz.server`), draws the scene (:func:`~twistwalk.viz.scene.build_scene`)
and stops the server on exit; :meth:`MeshcatView.static_html` gives the
self-contained HTML of the scene with the text overlay.
"""

from __future__ import annotations

import contextlib
import io
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

from twistwalk.viz.motion import DEFAULT_FPS
from twistwalk.viz.overlay import inject_overlay
from twistwalk.viz.scene import SceneInfo, build_scene
from twistwalk.viz.server import (
    DEFAULT_HOST,
    ViewerServerError,
    import_meshcat,
    start_meshcat_server,
)

if TYPE_CHECKING:  # pragma: no cover
    from twistwalk.model.biped import Biped


class MeshcatView:
    """A meshcat server subprocess with a connected :class:`meshcat.Visualizer`.

    Use as a context manager (or call :meth:`close`) so the server is stopped::

        with MeshcatView() as view:
            view.show(load_run("runs/paper"))
            print(view.url)

    Parameters
    ----------
    timeout_s : float
        How long to wait for the server to start and for each command to be
        acknowledged.
    host : str
        Address the viewer's web server listens on (default 127.0.0.1: this
        machine only; ``0.0.0.0`` for every interface).
    """

    def __init__(self, timeout_s: float = 30.0, host: str = DEFAULT_HOST) -> None:
        meshcat = import_meshcat()
        import zmq

        self.timeout_s = float(timeout_s)
        self.server = start_meshcat_server(timeout_s, host)
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints its URL
                self.vis = meshcat.Visualizer(zmq_url=self.server.zmq_url)
            sock = self.vis.window.zmq_socket
            sock.setsockopt(zmq.RCVTIMEO, int(self.timeout_s * 1000))
            sock.setsockopt(zmq.SNDTIMEO, int(self.timeout_s * 1000))
            sock.setsockopt(zmq.LINGER, 0)
        except BaseException:
            self.server.stop()
            raise
        self.scene: SceneInfo | None = None

    @property
    def url(self) -> str:
        """URL of the viewer page."""
        return self.server.web_url

    def show(
        self,
        motion: Any,
        biped: Biped | None = None,
        fps: float = DEFAULT_FPS,
        speed: float = 1.0,
        play: bool = True,
        repetitions: int = 1,
    ) -> SceneInfo:
        """Draw ``motion`` (see :func:`build_scene`) and return what was drawn."""
        with self._answering():
            self.scene = build_scene(
                self.vis, motion, biped, fps=fps, speed=speed, play=play, repetitions=repetitions
            )
        return self.scene

    def static_html(self) -> str:
        """Self-contained HTML of the current scene and animation, with the text overlay.

        meshcat's ``static_html`` plus :data:`~twistwalk.viz.overlay.OVERLAY_JS`.
        """
        with self._answering():
            return inject_overlay(self.vis.static_html())

    @contextlib.contextmanager
    def _answering(self) -> Iterator[None]:
        import zmq

        try:
            yield
        except zmq.ZMQError as exc:
            state = "running" if self.server.alive() else f"exited ({self.server.process.poll()})"
            raise ViewerServerError(
                f"the meshcat server at {self.server.zmq_url} did not answer within "
                f"{self.timeout_s} s (server {state}): {exc}"
            ) from None

    def close(self) -> None:
        """Disconnect and stop the server (idempotent)."""
        window = getattr(getattr(self, "vis", None), "window", None)
        if window is not None and not window.zmq_socket.closed:
            window.zmq_socket.close(linger=0)
        self.server.stop()

    def __enter__(self) -> MeshcatView:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


__all__ = ["MeshcatView"]
