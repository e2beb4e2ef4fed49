"""``mbsrail explore SCENE``: the design explorer, served on 127.0.0.1 until Ctrl-C.

Exit codes: 0 after Ctrl-C, SIGTERM or ``--serve-seconds`` (stopping is how a server ends, as
``mbsrail replay --web``), 2 for invalid input (scene, ``--set``, ``--port``, a port in use,
a scene the frequency engine cannot take) with one ``error:`` line naming it.

Bokeh, tornado and the model are imported only once the arguments are valid: bad input answers
without their import (about 0.5 s for bokeh's server and plotting here).
"""
from __future__ import annotations

import argparse
import math
import signal
import sys
from pathlib import Path

from mbsrail.scene.schema import SceneError, load_scene

EXIT_OK, EXIT_INPUT = 0, 2


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer 0..65535 (0: a free port), got '{text[:80]}'") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"must be an integer 0..65535 (0: a free port), got {port}")
    return port


def _seconds(text: str) -> float:
    try:
        s = float(text)
    except ValueError:
        s = math.nan
    if not (math.isfinite(s) and s > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds, got '{text[:80]}'")
    return s


def build_parser(prog: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=prog, description="Interactive design explorer in the browser: sliders for the "
                                "lateral suspension and the speed, panels from the frequency engine.")
    p.add_argument("scene", help="scene file (YAML), e.g. scenes/ref.yaml")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scene key before exploring (repeatable)")
    p.add_argument("--port", type=_port, default=0, help="port on 127.0.0.1 (default 0: a free one)")
    p.add_argument("--out", type=Path, default=Path("."), help="folder the export button writes scenes to (default .)")
    p.add_argument("--serve-seconds", type=_seconds, default=None, help=argparse.SUPPRESS)  # tests: stop by itself
    return p


def main(argv: list[str] | None = None, prog: str = "mbsrail explore") -> int:
    from mbsrail.explore.compute import (  # lazy: numba's compiled model, after the input checks
        Explorer,
        initial_values,
    )
    try:
        args = build_parser(prog).parse_args(argv)
    except SystemExit as exc:  # argparse printed the usage and its message
        return EXIT_OK if exc.code == 0 else EXIT_INPUT

    try:
        scene = load_scene(args.scene, args.overrides)
    except SceneError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    if args.out.exists() and not args.out.is_dir():
        print(f"error: --out {args.out}: exists and is not a folder", file=sys.stderr)
        return EXIT_INPUT
    from tornado.netutil import bind_sockets  # lazy: tornado 150 ms at import (tools/import_costs.py)

    try:  # bound first (a port in use fails at once) and here, not by bokeh's Server: the websocket
        # origin it allows must name the port a 0 picked
        sockets = bind_sockets(args.port, address="127.0.0.1")
    except OSError as exc:
        print(f"error: --port {args.port}: cannot listen on 127.0.0.1:{args.port}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_INPUT

    explorer = Explorer(scene)
    try:  # the first evaluation checks the frequency engine takes the scene (and compiles/loads its kernels)
        explorer.evaluate(initial_values(scene))
    except SceneError as exc:
        for s in sockets:
            s.close()
        print(f"error: {args.scene}: the explorer needs a scene the frequency engine supports: {exc}", file=sys.stderr)
        return EXIT_INPUT
    return serve(explorer, sockets, args.out.resolve(), args.serve_seconds)


def serve(explorer, sockets: list, export_dir: Path, serve_seconds: float | None) -> int:
    """Serve the page on the bound ``sockets`` until Ctrl-C, SIGTERM or ``serve_seconds``."""
    from bokeh.application import Application  # lazy: bokeh 1.2 s at import (tools/import_costs.py)
    from bokeh.application.handlers.function import FunctionHandler  # lazy: bokeh 1.2 s at import (tools/import_costs.py)
    from bokeh.server.server import BaseServer  # lazy: bokeh 1.2 s at import (tools/import_costs.py)
    from bokeh.server.tornado import BokehTornado  # lazy: bokeh 1.2 s at import (tools/import_costs.py)
    from tornado.httpserver import HTTPServer  # lazy: tornado 150 ms at import (tools/import_costs.py)
    from tornado.ioloop import IOLoop  # lazy: tornado 150 ms at import (tools/import_costs.py)

    from mbsrail.explore.app import (  # lazy: numba's compiled model, after the input checks
        build_document,
        stop_workers,
    )


    port = sockets[0].getsockname()[1]
    app = Application(FunctionHandler(lambda doc: build_document(doc, explorer, export_dir)))
    tornado_app = BokehTornado({"/": app}, extra_websocket_origins=[f"127.0.0.1:{port}"])
    http = HTTPServer(tornado_app)
    http.add_sockets(sockets)
    loop = IOLoop.current()
    server = BaseServer(loop, tornado_app, http)

    def stop(*_args) -> None:
        loop.add_callback(loop.stop)  # thread- and signal-safe: wakes the loop

    old = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        server.start()
        if serve_seconds is not None:
            loop.call_later(serve_seconds, loop.stop)
        print(f"explore: open http://127.0.0.1:{port}/  (Ctrl-C to stop)", flush=True)
        loop.start()
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        stop_workers()
        server.stop(wait=False)
        http.stop()
    print("explore: stopped", flush=True)
    return EXIT_OK


if __name__ == "__main__":
    from mbsrail.core.process import exit_command

    exit_command(main())
