"""The local meshcat server, and meshcat as an optional dependency.

Meshcat's server is a subprocess (``meshcat.servers.zmqserver``, a ZeroMQ/web
bridge on tornado); it searches upward from port 7000 (web) and 6000 (ZeroMQ)
for a free port. :func:`start_meshcat_server` starts it and reports the ports
it skipped; :meth:`MeshcatServer.stop` stops it (so does the parent's death,
on Linux).

meshcat is an optional dependency (``pip install "twistwalk[viz]"``): importing
this module does not import it; :func:`import_meshcat` does, or raises
:class:`ViewerDependencyError` with the install hint.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import re
import select
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from twistwalk.errors import ParameterError, TwistwalkError
from twistwalk.viz.overlay import OVERLAY_JS

#: Install hint shown when meshcat is missing.
INSTALL_HINT = 'pip install "twistwalk[viz]"'


class ViewerDependencyError(TwistwalkError, ImportError):
    """meshcat (the optional viewer dependency) is not installed."""


class ViewerServerError(TwistwalkError, RuntimeError):
    """The meshcat server could not be started or stopped answering."""


def import_meshcat() -> Any:
    """Import and return the ``meshcat`` package, or raise ViewerDependencyError with a hint."""
    try:
        import meshcat
        import meshcat.animation
        import meshcat.geometry
        import meshcat.transformations  # noqa: F401
    except ImportError as exc:
        raise ViewerDependencyError(
            f"the 3D view needs the meshcat package ({exc}); install it with: {INSTALL_HINT}"
        ) from None
    return meshcat


#: Runs meshcat's ZeroMQ/web bridge, dying with its parent on Linux (PR_SET_PDEATHSIG).
#: argv: parent pid, web host. ZeroMQ listens on 127.0.0.1 only; the web server on
#: the web host only (meshcat's own ``main`` listens on every interface). The
#: viewer page (``/static/`` and ``/static/index.html``) is served with the overlay
#: script (:data:`~twistwalk.viz.overlay.OVERLAY_JS`) added.
_SERVER_BOOTSTRAP = """\
import ctypes, os, signal, sys
import tornado.routing
parent, web_host = int(sys.argv[1]), sys.argv[2]
try:
    ctypes.CDLL(None).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG
except (OSError, AttributeError):
    pass
if os.getppid() != parent:
    sys.exit(0)
import tornado.web
from meshcat.servers import zmqserver
OVERLAY = {overlay!r}

class Index(tornado.web.RequestHandler):
    def get(self, *args):
        with open(os.path.join(zmqserver.VIEWER_ROOT, zmqserver.VIEWER_HTML)) as f:
            page = f.read()
        i = page.rfind("</body>")
        self.set_header("Cache-Control", "no-store, no-cache, must-revalidate, max-age=0")
        self.set_header("Content-Type", "text/html; charset=utf-8")
        self.write(page[:i] + OVERLAY + page[i:])

base_make_app = zmqserver.ZMQWebSocketBridge.make_app

def make_app(self):
    app = base_make_app(self)
    app.wildcard_router.rules.insert(
        0, tornado.routing.Rule(tornado.routing.PathMatches(r"/static/(index\\.html)?$"), Index)
    )
    listen = app.listen
    app.listen = lambda port, **kw: listen(port, address=web_host, **kw)
    return app

zmqserver.ZMQWebSocketBridge.make_app = make_app
bridge = zmqserver.ZMQWebSocketBridge(host="127.0.0.1")
shown = "[" + web_host + "]" if ":" in web_host else web_host
print("zmq_url=" + bridge.zmq_url, flush=True)
print("web_url=http://%s:%d/static/" % (shown, bridge.fileserver_port), flush=True)
try:
    bridge.run()
except KeyboardInterrupt:
    pass
"""

#: Default address of the viewer's web server: this machine only.
DEFAULT_HOST = "127.0.0.1"

_PORT_IN_USE = re.compile(r"Port: (\d+) in use")


@dataclass
class MeshcatServer:
    """A running ``meshcat.servers.zmqserver`` subprocess.

    Attributes
    ----------
    process : subprocess.Popen
        The server process.
    zmq_url, web_url : str
        Where it listens for commands and serves the viewer page.
    skipped_ports : tuple of int
        Ports it found in use before the ones it took (both searches).
    """

    process: subprocess.Popen
    zmq_url: str
    web_url: str
    skipped_ports: tuple[int, ...] = ()
    _stderr: Any = field(default=None, repr=False)

    @property
    def web_port(self) -> int:
        """TCP port of the web page."""
        return int(re.search(r":(\d+)/", self.web_url).group(1))  # type: ignore[union-attr]

    @property
    def skipped_web_ports(self) -> tuple[int, ...]:
        """Web ports found in use (the search starts at 7000)."""
        from meshcat.servers.zmqserver import DEFAULT_FILESERVER_PORT

        return tuple(p for p in self.skipped_ports if DEFAULT_FILESERVER_PORT <= p < self.web_port)

    def alive(self) -> bool:
        """Whether the server process is still running."""
        return self.process.poll() is None

    def stop(self, timeout_s: float = 5.0) -> None:
        """Terminate the server (kill it if it does not exit within ``timeout_s``)."""
        proc = self.process
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout_s)
        if proc.stdout is not None:
            proc.stdout.close()
        if self._stderr is not None:
            self._stderr.close()
            self._stderr = None


def start_meshcat_server(timeout_s: float = 30.0, host: str = DEFAULT_HOST) -> MeshcatServer:
    """Start meshcat's ZeroMQ/web server as a subprocess and wait for its URLs.

    The server takes the first free ports from 6000 (ZeroMQ, on 127.0.0.1) and
    7000 (web, ``http://HOST:PORT/static/``; listening on ``host`` only, by
    default 127.0.0.1: this machine); the ports it skipped are reported in
    :attr:`MeshcatServer.skipped_ports`. The server is stopped by
    :meth:`MeshcatServer.stop`, at interpreter exit, and, on Linux, when the
    thread that started it ends (``PR_SET_PDEATHSIG``: also if this process is
    killed), so that no server is left behind.

    Raises
    ------
    ViewerDependencyError
        If meshcat is not installed.
    ViewerServerError
        If the server exits or prints no URL within ``timeout_s``.
    """
    meshcat = import_meshcat()
    env = dict(os.environ)
    site = os.path.dirname(os.path.dirname(os.path.abspath(meshcat.__file__)))
    env["PYTHONPATH"] = os.pathsep.join(p for p in (site, env.get("PYTHONPATH")) if p)
    stderr = tempfile.TemporaryFile()
    if not isinstance(host, str) or not host.strip() or any(c.isspace() for c in host):
        raise ParameterError(f"--host {host!r} must be a host name or an IP address")
    code = _SERVER_BOOTSTRAP.format(overlay=f"<script>{OVERLAY_JS}</script>")
    cmd = [sys.executable, "-u", "-c", code, str(os.getpid()), host]
    proc = subprocess.Popen(
        cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=stderr, env=env
    )
    urls: dict[str, str] = {}
    deadline = time.monotonic() + timeout_s
    fd = proc.stdout.fileno()  # type: ignore[union-attr]
    pending = b""
    try:
        while len(urls) < 2:
            left = deadline - time.monotonic()
            if left <= 0:
                raise ViewerServerError(f"the meshcat server printed no URL within {timeout_s} s")
            ready, _, _ = select.select([fd], [], [], min(left, 0.5))
            if not ready:
                if proc.poll() is not None:
                    break
                continue
            chunk = os.read(fd, 4096)  # unbuffered: select() sees everything not yet read
            if not chunk:
                break
            pending += chunk
            *lines, pending = pending.split(b"\n")
            for raw in lines:
                line = raw.decode("utf-8", "replace").strip()
                for key in ("zmq_url", "web_url"):
                    if line.startswith(key + "="):
                        urls[key] = line.split("=", 1)[1]
        if len(urls) < 2:
            stderr.seek(0)
            tail = stderr.read().decode("utf-8", "replace").strip().splitlines()[-1:]
            raise ViewerServerError(
                f"the meshcat server exited with code {proc.poll()} before printing its URL"
                + (f": {tail[0]}" if tail else "")
            )
    except BaseException:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()  # type: ignore[union-attr]
        stderr.close()
        raise
    stderr.seek(0)
    skipped = tuple(int(p) for p in _PORT_IN_USE.findall(stderr.read().decode("utf-8", "replace")))
    # keep reading stdout so that the server never blocks on a full pipe
    threading.Thread(target=_drain, args=(proc.stdout,), daemon=True).start()
    atexit.register(_kill_at_exit, proc)  # in case close() is never called
    return MeshcatServer(proc, urls["zmq_url"], urls["web_url"], skipped, stderr)


def _drain(stream: Any) -> None:
    with contextlib.suppress(OSError, ValueError):
        for _ in stream:
            pass


def _kill_at_exit(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.kill()
        proc.wait()


__all__ = [
    "DEFAULT_HOST",
    "INSTALL_HINT",
    "MeshcatServer",
    "ViewerDependencyError",
    "ViewerServerError",
    "import_meshcat",
    "start_meshcat_server",
]
