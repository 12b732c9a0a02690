"""``posture view [RESULTS_DIR | KB_FILE]``: serve the web viewer and print its URL.

The server binds 127.0.0.1 by default. To look from another machine, tunnel the port
(``ssh -L 8080:127.0.0.1:8080 host``, then open http://127.0.0.1:8080/ locally), or pass
``--host 0.0.0.0`` on a trusted network.
"""
from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("source", nargs="?", type=Path,
                        help="a results folder (one trial or a 'posture batch' --out folder) or a kb file")
    parser.add_argument("--host", default="127.0.0.1",
                        help="interface to listen on (default 127.0.0.1; 0.0.0.0 exposes the data to the network)")
    parser.add_argument("--port", type=int, default=8080, help="port (default 8080; 0 picks a free one)")
    parser.add_argument("--package", metavar="NAME|FILE",
                        help="vehicle package to draw: 'sedan', 'suv' (bundled) or a package JSON/YAML file")
    parser.add_argument("--seat-mesh", type=Path, metavar="FILE", help="seat or cabin mesh (STL, OBJ, GLB) to draw")
    parser.add_argument("--seat-units", default="m", choices=("m", "cm", "mm", "in"),
                        help="length unit of --seat-mesh (STL and OBJ carry none; default m)")


def run(args: argparse.Namespace) -> int:
    from posture.package import bundled_package, load_package

    from .app import main

    package = None
    if args.package:
        path = Path(args.package)
        package = load_package(path) if path.suffix else bundled_package(args.package)
    main(args.source, host=args.host, port=args.port, package=package,
         seat_mesh=args.seat_mesh, seat_units=args.seat_units)
    return 0
