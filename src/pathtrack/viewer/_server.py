"""meshcat's server, bound to one address, that never outlives the process that started it.

meshcat 0.3.2's ``meshcat-server`` binds its web server to every interface while the
URL it prints says 127.0.0.1, and it lives on when the Python process that started it
is killed. This module runs the same server (meshcat's ``ZMQWebSocketBridge``) with
both sockets on ``--host`` only, and ends it when ``--parent`` is gone: at once on
Linux (the kernel's parent-death signal), within half a second elsewhere.

Run by :class:`pathtrack.viewer.Viewer`; by hand::

    python -m pathtrack.viewer._server --host 127.0.0.1 --parent PID
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from typing import Any

#: How often the server checks that its parent is alive (seconds).
PARENT_POLL_S = 0.5


def _die_with_parent() -> None:
    """Ask Linux to send SIGTERM to this process when its parent dies (no-op elsewhere)."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # pragma: no cover - no prctl: the poll still ends it
        pass


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--parent", type=int, default=None,
                        help="end when the process with this pid has gone")
    args = parser.parse_args(argv)
    _die_with_parent()
    if args.parent is not None and os.getppid() != args.parent:
        return 0  # the parent died before the request above took effect

    import tornado.ioloop
    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    host = args.host

    class Bridge(ZMQWebSocketBridge):  # type: ignore[misc]
        def make_app(self) -> Any:
            app = super().make_app()
            listen = app.listen
            app.listen = lambda port, **kwargs: listen(port, address=host, **kwargs)
            return app

    bridge = Bridge(host=host)
    loop = tornado.ioloop.IOLoop.current()

    signal.signal(signal.SIGINT, signal.SIG_DFL)  # end without a traceback, like SIGTERM
    if args.parent is not None:
        parent = args.parent

        def check_parent() -> None:
            if os.getppid() != parent:
                loop.stop()

        tornado.ioloop.PeriodicCallback(check_parent, PARENT_POLL_S * 1000).start()
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    loop.start()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
