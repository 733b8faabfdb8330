"""A meshcat server bound to the loopback address only: meshcat's ZeroMQ-websocket bridge, run as a program.

meshcat 0.3.2's own launcher (``python -m meshcat.servers.zmqserver``) binds its HTTP file server to every
interface and uses the host only for the ZeroMQ URL; this program binds both sockets to ``127.0.0.1``. It prints
its two URLs like meshcat's launcher, one a line::

    zmq_url=tcp://127.0.0.1:6000
    web_url=http://127.0.0.1:7000/static/

and exits when its standard input closes (its parent stopped or died), so it never outlives the process that
started it. :class:`nsppc.viz.meshcat_client.LoopbackServer` starts and stops it.

Run it with ``python -m nsppc.viz.meshcat_server`` or as a file (``python -P .../meshcat_server.py``, which skips
importing the package): it imports only the standard library and meshcat.

Usage::

    python -m nsppc.viz.meshcat_server [--host 127.0.0.1] [--meshcat-path DIR]
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
from collections.abc import Sequence
from typing import Any

__all__ = ["LOOPBACK", "main", "parse_args"]

#: The only address the server binds.
LOOPBACK = "127.0.0.1"


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """The program's options.

    Args:
        argv: The arguments (default: ``sys.argv[1:]``).

    Returns:
        ``host`` (a loopback address) and ``meshcat_path`` (a folder to search for meshcat last, or ``None``).
    """
    parser = argparse.ArgumentParser(prog="python -m nsppc.viz.meshcat_server", description=__doc__.split("\n")[0])
    parser.add_argument("--host", default=LOOPBACK, help=f"address of both sockets (default {LOOPBACK})")
    parser.add_argument(
        "--meshcat-path", default=None, help="folder holding the meshcat package, searched after everything else"
    )
    args = parser.parse_args(argv)
    if not (args.host == "localhost" or args.host.startswith("127.") or args.host == "::1"):
        parser.error(f"--host must be a loopback address, got {args.host!r}")
    return args


def _bridge_class() -> Any:
    """The class of meshcat's bridge with its HTTP server bound to the bridge's host.

    Imported here, not at the top: meshcat may be on a path given on the command line.
    """
    from meshcat.servers import zmqserver

    class LoopbackBridge(zmqserver.ZMQWebSocketBridge):  # type: ignore[misc]  # meshcat is untyped
        """The bridge, whose tornado application listens on ``self.host`` only (meshcat: every interface)."""

        def make_app(self) -> Any:
            app = super().make_app()
            listen = app.listen
            host = self.host

            def listen_on_host(port: int, address: str | None = None, **kwargs: Any) -> Any:
                return listen(port, address=host, **kwargs)

            app.listen = listen_on_host
            return app

    return LoopbackBridge


def _exit_with_parent() -> None:
    """Block until standard input closes, then end the process at once (no cleanup is needed)."""
    sys.stdin.buffer.read()
    os._exit(0)


def main(argv: Sequence[str] | None = None) -> None:
    """Run the server until standard input closes.

    Args:
        argv: The arguments (default: ``sys.argv[1:]``; see the module docstring).
    """
    args = parse_args(argv)
    if args.meshcat_path and args.meshcat_path not in sys.path:
        sys.path.append(args.meshcat_path)  # the meshcat the parent imported, after everything else
    threading.Thread(target=_exit_with_parent, name="exit-with-parent", daemon=True).start()
    bridge = _bridge_class()(host=args.host)
    print("zmq_url=" + bridge.zmq_url, flush=True)
    print("web_url=" + bridge.web_url, flush=True)
    bridge.run()


if __name__ == "__main__":
    main()
