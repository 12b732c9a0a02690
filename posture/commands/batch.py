"""``posture batch MANIFEST.csv --out DIR``: every trial of a manifest, resumable, in parallel."""
from __future__ import annotations

import argparse
import os
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("manifest", type=Path,
                        help="CSV with columns capture, subject, stature_m, mass_kg, sex [, static, grf]; "
                             "relative paths are resolved against the manifest's folder")
    parser.add_argument("--out", type=Path, required=True, help="results folder: one sub-folder per trial")
    parser.add_argument("--workers", type=int, default=1,
                        help=f"parallel worker processes (this machine has {os.cpu_count()} cores; default 1)")
    parser.add_argument("--resume", action="store_true",
                        help="skip trials already finished with the same inputs (summary.json present, hashes match)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run on a Dask distributed cluster, e.g. tcp://host:8786 (instead of --workers)")
    parser.add_argument("--reference-seat", type=Path, metavar="CSV",
                        help="seat acceleration (time_s, z_ms2) for the vibration indices; default: the bundled road signal")
    parser.add_argument("--cutoff-hz", type=float, default=6.0,
                        help="low-pass cut-off of the joint coordinates before inverse dynamics (default 6 Hz)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from posture.batch import read_manifest, run_batch

    trials = read_manifest(args.manifest)
    table = run_batch(trials, args.out, workers=args.workers, resume=args.resume, scheduler=args.scheduler,
                      options={"cutoff_hz": args.cutoff_hz,
                               **({"reference_seat": str(args.reference_seat)} if args.reference_seat else {})},
                      progress=not args.no_progress)
    counts = table["status"].value_counts()
    print(f"{len(table)} trials: {counts.get('ok', 0)} processed, {counts.get('skipped', 0)} already done, "
          f"{counts.get('failed', 0)} failed. Summary: {Path(args.out) / 'batch_summary.csv'}")
    for row in table[table["status"] == "failed"].itertuples():
        print(f"  failed {row.trial}: {row.error}")
    return 1 if counts.get("failed", 0) else 0
