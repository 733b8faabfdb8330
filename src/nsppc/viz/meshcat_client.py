"""The client side of the loopback meshcat server: start it, draw through it, take its static page, stop it.

:class:`LoopbackServer` runs :mod:`nsppc.viz.meshcat_server` in a child process with both its sockets bound to
``127.0.0.1``; :func:`static_scene` draws a scene through it and returns meshcat's static HTML export. The
server can be launched ahead of its use (:meth:`LoopbackServer.launch`, so that its start overlaps other work)
and is stopped (killed and waited for) by its owner; it also exits by itself when this process dies (it watches
its standard input).

>>> page = static_scene(lambda vis: vis["box"].set_object(meshcat.geometry.Box([1, 1, 1])))  # doctest: +SKIP
"""

from __future__ import annotations

import contextlib
import queue
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO, Any

import meshcat
import zmq
from meshcat.visualizer import ViewerWindow

from nsppc.viz import meshcat_server
from nsppc.viz.errors import ReplayError
from nsppc.viz.meshcat_server import LOOPBACK

__all__ = [
    "LOOPBACK",
    "SERVER_REPLY_TIMEOUT",
    "SERVER_START_TIMEOUT",
    "LoopbackServer",
    "ServerWindow",
    "server_command",
    "static_scene",
]

#: Seconds to wait for the meshcat server to start [s].
SERVER_START_TIMEOUT = 30.0
#: Seconds to wait for the meshcat server to answer one request (the static export of a meshed robot is large) [s].
SERVER_REPLY_TIMEOUT = 120.0


def server_command() -> list[str]:
    """The command that runs :mod:`nsppc.viz.meshcat_server` on the loopback address, with this interpreter.

    The module runs as a file (``-P``: its folder is not put on ``sys.path``), which skips importing the nsppc
    package; it is told where this process found meshcat, in case that is not on the child's default path.
    """
    meshcat_parent = str(Path(meshcat.__file__).resolve().parent.parent)
    script = str(Path(meshcat_server.__file__).resolve())
    return [sys.executable, "-u", "-P", script, "--host", LOOPBACK, "--meshcat-path", meshcat_parent]


class LoopbackServer:
    """A meshcat server in a child process, bound to the loopback address only.

    Attributes:
        proc: The server process.
        zmq_url: Its ZeroMQ URL (``tcp://127.0.0.1:<port>``), once :meth:`wait_ready` has returned.
        web_url: Its viewer's URL (``http://127.0.0.1:<port>/static/``; not needed for a static export).
    """

    def __init__(self, proc: subprocess.Popen[bytes], stderr: IO[bytes]) -> None:
        self.proc = proc
        self.zmq_url = ""
        self.web_url = ""
        self._stderr = stderr

    @classmethod
    def launch(cls, command: Sequence[str] | None = None) -> LoopbackServer:
        """Start a server process without waiting for it (:meth:`wait_ready` waits).

        Args:
            command: The program to run (default :func:`server_command`); it must print the two URL lines of
                :mod:`nsppc.viz.meshcat_server`.

        Returns:
            The launched server; call :meth:`stop` when done.
        """
        stderr = tempfile.TemporaryFile()  # noqa: SIM115 - closed by stop(), which every path reaches
        try:
            proc = subprocess.Popen(
                list(command) if command is not None else server_command(),
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=stderr,
            )
        except BaseException:
            stderr.close()
            raise
        return cls(proc, stderr)

    @classmethod
    def start(cls, timeout: float = SERVER_START_TIMEOUT, command: Sequence[str] | None = None) -> LoopbackServer:
        """Start a server and wait until it has printed its URLs.

        Args:
            timeout: Seconds to wait for the server to start [s].
            command: The program to run (default :func:`server_command`).

        Returns:
            The running server; call :meth:`stop` when done.

        Raises:
            ReplayError: The server exited, did not start in time, or reported a non-loopback address (it is
                stopped before the error propagates).
        """
        server = cls.launch(command)
        try:
            server.wait_ready(timeout)
        except BaseException:
            server.stop()
            raise
        return server

    def wait_ready(self, timeout: float = SERVER_START_TIMEOUT) -> None:
        """Wait until the server has printed its URLs (at once if it already has).

        Args:
            timeout: Seconds to wait [s].

        Raises:
            ReplayError: The server exited, did not start in time, or reported a non-loopback address (the
                caller stops it).
        """
        if self.zmq_url:
            return
        lines = self._read_lines(2, timeout)
        zmq_url = _after(lines[0], "zmq_url=")
        web_url = _after(lines[1], "web_url=")
        for url in (zmq_url, web_url):
            if f"//{LOOPBACK}:" not in url:
                raise ReplayError(f"the meshcat server reported {url!r}, not an address on {LOOPBACK}")
        self.zmq_url, self.web_url = zmq_url, web_url

    def _read_lines(self, count: int, timeout: float) -> list[str]:
        """Read ``count`` lines of the server's output, waiting at most ``timeout`` seconds in all."""
        lines: queue.Queue[bytes] = queue.Queue()
        stdout = self.proc.stdout
        assert stdout is not None  # opened with PIPE

        def read() -> None:
            for _ in range(count):
                line = stdout.readline()
                lines.put(line)
                if not line:
                    return

        threading.Thread(target=read, name="meshcat-server-output", daemon=True).start()
        deadline = time.monotonic() + timeout
        out: list[str] = []
        while len(out) < count:
            try:
                line = lines.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                raise ReplayError(
                    f"the meshcat server did not start within {timeout:g} s{self._stderr_tail()}"
                ) from None
            if not line:
                self.proc.wait(timeout=5.0)
                raise ReplayError(
                    f"the meshcat server exited with code {self.proc.returncode} before it started{self._stderr_tail()}"
                )
            out.append(line.decode("utf-8", "replace").strip())
        return out

    def _stderr_tail(self) -> str:
        try:
            self._stderr.seek(0)
            text = self._stderr.read().decode("utf-8", "replace").strip()
        except (OSError, ValueError):
            return ""
        return f"; its error output ends with:\n{text[-2000:]}" if text else ""

    @property
    def running(self) -> bool:
        """Whether the server process is still alive."""
        return self.proc.poll() is None

    def stop(self) -> None:
        """Kill the server process and wait for it; safe to call more than once."""
        try:
            if self.proc.poll() is None:
                self.proc.kill()
            self.proc.wait(timeout=30.0)
        finally:
            for pipe in (self.proc.stdin, self.proc.stdout):
                if pipe is not None:
                    with contextlib.suppress(OSError):  # a broken pipe to a dead process
                        pipe.close()
            self._stderr.close()


def _after(line: str, prefix: str) -> str:
    if not line.startswith(prefix):
        raise ReplayError(f"unexpected output from the meshcat server: {line!r} (expected {prefix}...)")
    return line[len(prefix) :]


class ServerWindow(ViewerWindow):  # type: ignore[misc]  # meshcat is untyped
    """meshcat's client window on an already running server, with timeouts and no console output.

    It has a ZeroMQ context of its own, closed with it: meshcat's is made once at import, and a context made
    before a ``fork`` does not work in the child (an export in a forked worker would wait for its timeout).
    """

    def __init__(self, zmq_url: str, web_url: str, timeout: float) -> None:
        """Connect to the server.

        Args:
            zmq_url: The server's ZeroMQ URL.
            web_url: Its viewer's URL.
            timeout: Seconds to wait for each reply [s].
        """
        # ViewerWindow.__init__ would print the URL and ask the server for it; set its attributes directly.
        self.server_proc = None
        self.zmq_url = zmq_url
        self.web_url = web_url
        self.context = zmq.Context()
        self.zmq_socket = self.context.socket(zmq.REQ)
        milliseconds = round(timeout * 1000)
        self.zmq_socket.setsockopt(zmq.RCVTIMEO, milliseconds)
        self.zmq_socket.setsockopt(zmq.SNDTIMEO, milliseconds)
        self.zmq_socket.setsockopt(zmq.LINGER, 0)
        self.zmq_socket.connect(zmq_url)
        self._timeout = timeout

    def send(self, command: Any) -> None:
        """Send one drawing command and wait for the server's acknowledgement."""
        try:
            super().send(command)
        except zmq.Again:
            raise ReplayError(f"the meshcat server did not answer within {self._timeout:g} s") from None

    def get_scene(self) -> str:
        """The static HTML of the scene."""
        try:
            return str(super().get_scene())
        except zmq.Again:
            raise ReplayError(f"the meshcat server did not export the scene within {self._timeout:g} s") from None

    def close(self) -> None:
        """Close the socket and its context (the server is stopped by its owner)."""
        self.zmq_socket.close(linger=0)
        self.context.term()


def static_scene(build: Callable[[Any], None], server: LoopbackServer | None = None) -> str:
    """The static HTML of the meshcat scene drawn by ``build(visualizer)``, through a loopback server.

    Args:
        build: Draws the scene on the :class:`meshcat.Visualizer` it is given.
        server: A launched server to use, which the caller stops (one scene per server: meshcat keeps what
            it was sent); default: one started for this call only and stopped before it returns or raises.

    Returns:
        meshcat's static page: its viewer inlined and one ``fetch`` of a ``data:`` URL per drawing command.

    Raises:
        ReplayError: The server did not start or did not answer.
    """
    own = server is None
    active = LoopbackServer.start() if server is None else server
    window: ServerWindow | None = None
    try:
        active.wait_ready()
        window = ServerWindow(active.zmq_url, active.web_url, SERVER_REPLY_TIMEOUT)
        vis = meshcat.Visualizer(window=window)
        build(vis)
        return str(vis.static_html())
    finally:
        try:
            if window is not None:
                window.close()
        finally:
            if own:
                active.stop()
