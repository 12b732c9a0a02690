"""``posture batch MANIFEST.csv --out DIR``: every trial of a manifest, resumable, in parallel.

The counts go to stdout; one line per row that is not ``ok`` (and every note) to stderr. Exit
status 0 when every row is ``ok`` or ``poor``, 1 when a row failed (an error, a failed trial, a
duplicate row), 2 when the batch cannot run at all (no manifest, another batch holds --out).
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

#: the manifest's columns as ``--help`` lists them (tests/test_cli_help.py checks it names every
#: column posture.batch reads: REQUIRED_COLUMNS, OPTIONAL_COLUMNS, LIST_COLUMNS, TEXT_COLUMNS)
MANIFEST_HELP = """manifest columns (CSV, one row per trial; header names as here, in any order):
  capture    required  the trial's capture file (.c3d, .trc, .csv)
  subject    required  subject name; a subject's trials share its personalisation
  stature_m  required  stature, m (1.62, not 162)
  mass_kg    required  body mass, kg
  sex        required  female or male (f, m, woman, man are read as such)
  static     optional  static trial of the subject (personalises the skeleton)
  grf        optional  ground reaction forces: an OpenSim GRF .mot or a C3D with force plates
  inertia    optional  the subject's segment masses calibrated on trials with force plates
                       ('posture calibrate'); default the anthropometric tables'
  hips_from  optional  motion trials of the subject, separated by ';' (the row's own capture may
                       be one), to locate the hips on before the fit ('posture process --hips-from')
  trial      optional  the trial's name and results folder (default: the capture file's name)
  task       optional  what the subject did ('driving (sedan)', 'sit-to-stand');
                       'posture kb build --task' keeps one task
  up_axis    optional  the capture's up axis (x, y, z, -y, ...) when the reader's guess is wrong
  forward_axis optional  the file's axis the subject faces (x, -x, z, ...) when the reader cannot
                       find it (no ASIS/PSIS markers, no walking: it keeps the file's +x)
  units      optional  the capture's length unit (mm, cm, m, in) when its file states none or a wrong one
  seated     optional  'all' when every frame is seated (no legs measured); default 'auto'
                       detects the seated frames
  girdle     optional  shoulder girdle: auto (default: when the capture's acromion markers move
                       against its thorax's, or the static trial, else the capture, has scapula
                       clusters), on or off; summary.json 'girdle' says which
relative paths are resolved against the manifest's folder; an empty cell means not given.\nother columns (notes, ...) are ignored, but one a letter off a column above (statik) is an error.\na row repeating another's capture, subject and settings is skipped; rows of one capture with other\nsettings (static, hips_from, ...) are variants, each in its own folder (name them in 'trial').
example:
  capture,subject,stature_m,mass_kg,sex,static,task
  S4/STS1.trc,S4,1.68,62.6,female,S4/static1.trc,sit-to-stand"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = MANIFEST_HELP
    parser.add_argument("manifest", type=Path,
                        help="CSV of trials (columns below); relative paths are resolved against its folder")
    parser.add_argument("--out", type=Path, required=True, help="results folder: one sub-folder per trial")
    parser.add_argument("--workers", type=int, default=1,
                        help=f"parallel worker processes (this machine has {os.cpu_count()} cores; default 1)")
    parser.add_argument("--resume", action="store_true",
                        help="skip trials already finished with the same inputs and code (summary.json present, hashes match)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run on a Dask distributed cluster, e.g. tcp://host:8786 (instead of --workers)")
    parser.add_argument("--reference-seat", type=Path, metavar="CSV",
                        help="seat acceleration (time_s, z_ms2) for the vibration indices; default: the bundled road signal")
    parser.add_argument("--cutoff-hz", type=float, default=6.0,
                        help="low-pass cut-off of the joint coordinates before inverse dynamics (default 6 Hz)")
    parser.add_argument("--gate", type=Path, metavar="CSV",
                        help="quality-gate limits (criterion,value rows over data/reference/quality_gate.csv; docs/quality.md)")
    parser.add_argument("--parquet", action="store_true",
                        help="also write one tidy Parquet table per quantity for the whole batch to OUT/parquet/ "
                             "(trial, subject, frame, time_s, seated, quantity, unit, value; pandas, DuckDB)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _without_arrow() -> None:
    """Keep pandas from loading pyarrow when no Parquet table is asked for: about 60-100 MB of every
    batch (measured: peak PSS of a 10-trial, 2-worker batch 434 -> 381 MB) and 0.5 s of its start. pandas
    then keeps text columns as Python strings; the trial files are byte for byte the same
    (tests/test_batch_real_captures.py). Only in a fresh process: one that has pandas keeps what it has."""
    if "pandas" not in sys.modules and "pyarrow" not in sys.modules:
        sys.modules["pyarrow"] = None  # 'import pyarrow' raises ImportError: pandas takes it as not installed


def run(args: argparse.Namespace) -> int:
    if not args.parquet and args.scheduler is None:  # a Dask cluster may want Arrow for itself
        _without_arrow()
    from posture.batch import read_manifest, run_batch

    trials = read_manifest(args.manifest)
    options = {"cutoff_hz": args.cutoff_hz,
               **({"reference_seat": str(args.reference_seat)} if args.reference_seat else {}),
               **({"gate": str(args.gate.resolve())} if args.gate else {})}
    if args.gate:
        from posture.quality import GateCriteria

        GateCriteria.from_file(args.gate)  # a bad table fails once, not once per trial
    table = run_batch(trials, args.out, workers=args.workers, resume=args.resume, scheduler=args.scheduler,
                      options=options, progress=not args.no_progress, parquet=args.parquet)
    status, run = table["status"].value_counts(), table["run"].value_counts()
    skipped = f", {status.get('skipped', 0)} skipped" if status.get("skipped", 0) else ""
    print(f"{len(table)} trials: {status.get('ok', 0)} ok, {status.get('poor', 0)} poor, {status.get('failed', 0)} failed{skipped} "
          f"({run.get('done', 0)} processed, {run.get('kept', 0)} kept from an earlier run, {run.get('error', 0)} "
          f"could not be processed, {run.get('duplicate', 0)} duplicate rows skipped). "
          f"Summary: {Path(args.out) / 'batch_summary.csv'}")
    for row in table.itertuples():
        if row.notes:
            print(f"  note {row.trial}: {row.notes}", file=sys.stderr)
        if row.status != "ok":
            print(f"  {row.status} {row.trial} (row {row.row}, {row.run}): {row.status_reasons}", file=sys.stderr)
    if args.parquet:
        written = table.attrs["parquet"]  # finished trials that are not failed (posture.parquet.write_summary_parquet)
        print(f"Parquet: {', '.join(str(p) for p in written.values()) or 'no finished trial'}"
              f"{' (failed trials left out)' if (table['status'] == 'failed').any() else ''}")
    return 1 if status.get("failed", 0) else 0
