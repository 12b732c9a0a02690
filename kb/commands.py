"""``posture kb build | query | population | validate``: the knowledge base from the command line."""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from posture.jsonify import print_json

if TYPE_CHECKING:  # imported where used: 'posture kb --help' needs neither pandas nor the models
    import pandas as pd


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="kb_command", metavar="ACTION", required=True)
    p = sub.add_parser("build", help="add per-trial results folders to a knowledge base (created if absent)")
    p.add_argument("results", type=Path, nargs="+", help="results folders (searched for trial folders)")
    p.add_argument("--out", type=Path, required=True, help="knowledge-base file, e.g. kb.sqlite")
    tasks = p.add_mutually_exclusive_group()
    tasks.add_argument("--task", default=None,
                       help="keep the trials of this task (its full name, or a part naming one task, e.g. 'driving'); "
                            "needed when the trials have several: postures of different tasks are not interpolated together")
    tasks.add_argument("--per-task", action="store_true",
                       help="one knowledge base per task: OUT kb.sqlite gives kb.<task>.sqlite for each")
    p.add_argument("--include-poor", action="store_true",
                   help="keep trials whose quality status is 'poor' (left out by default; 'failed' never goes in)")
    p.add_argument("--package", type=Path, metavar="NAME|FILE",
                   help="the trials' coordinates are in this vehicle package's frame (e.g. data/packages/sedan.json): "
                        "store each driver's H-point and eye point")
    p = sub.add_parser("query", help="predicted posture, seat position, torques, comfort and vibration for one body")
    p.add_argument("--kb", type=Path, required=True, help="knowledge-base file")
    p.add_argument("--stature", type=float, required=True, help="stature in m, e.g. 1.62")
    p.add_argument("--mass", type=float, required=True, help="mass in kg, e.g. 55")
    p.add_argument("--sex", help="female or male (default: sex-pooled models)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p = sub.add_parser("population", help="share of a population expected to sit comfortably, per angle")
    p.add_argument("--kb", type=Path, required=True, help="knowledge-base file")
    p.add_argument("--anthropometry", type=Path,
                   help="CSV of bodies (stature_m, mass_kg, sex; or ANSUR II form); default ANSUR II")
    p.add_argument("--sex", help="only this sex of the population")
    p.add_argument("--comfort-source", default="consensus", help="comfort ranges (see posture.comfort.load_ranges)")
    p.add_argument("--include-extrapolated", action="store_true",
                   help="count the bodies outside the measured subjects in the headline shares too")
    p.add_argument("--json", action="store_true", help="print JSON")
    p = sub.add_parser("validate", help="nested leave-one-subject-out error and interval coverage per quantity")
    p.add_argument("--kb", type=Path, required=True, help="knowledge-base file")
    p.add_argument("--truth", type=Path, help="CSV of ground truth: name, then one column per quantity")
    p.add_argument("--json", action="store_true", help="print JSON")


def _print_table(table: "pd.DataFrame", as_json: bool) -> None:
    if as_json:
        print_json(table)
    else:
        print(table.to_string(index=False, float_format=lambda v: f"{v:.3g}"))


def _pm(value: float, sd: float | None, width: int = 7, digits: int = 1) -> str:
    text = f"{value:{width}.{digits}f}"
    return text + (f" +- {sd:{width - 2}.{digits}f}" if isinstance(sd, float) and math.isfinite(sd) else "")


def _print_query(d: dict) -> None:
    from .query import SD_MEANING, sd_name

    b = d["body"]
    print(f"body: {b['stature_m']:.3f} m, {b['mass_kg']:.1f} kg, {b['sex'] or 'any sex'}; "
          f"extrapolated: {'yes' if d['extrapolated'] else 'no'} (hull distance {d['hull_distance']:.2f} sd)")
    print(f"every value is mean +- {SD_MEANING}")
    c = d["comfort"]
    print(f"  {'angle':22s} {'deg':>7s} {'+- sd':>8s}  P(inside range)  verdict (where half the drivers are)")
    for a, v in d["angles_deg"].items():
        p = c["probability_inside"].get(a)
        share = f"{p:15.2f}" if p is not None else f"{'no range':>15s}"
        print(f"  {a:22s} {_pm(v, d['angles_sd_deg'][a])}  {share}  {c['verdicts'].get(a, '')}")
    if d["positions_m"]:
        print("  seat position (vehicle frame, x forward of the accelerator heel point, z up):")
        for q, v in d["positions_m"].items():
            unit, digits = ("deg", 1) if q.endswith("_deg") else ("m", 3)
            print(f"  {q:22s} {_pm(v, d['positions_sd_m'][q], 8, digits)} {unit}")
    if c.get("all_inside_probability") is not None:
        di = c["discomfort_index_drivers"]
        print(f"  every ranged angle inside: P = {c['all_inside_probability']:.2f}; discomfort index of drivers of this "
              f"body, sampled from the predicted angles (0 = all centred) {di['mean']:.3f} +- {di['sd']:.3f}, 90 % of "
              f"drivers {di['p05']:.3f}-{di['p95']:.3f}")
    sds = {**d.get("torques_sd_nm", {}), **d.get("contacts_sd_n", {})}
    for group in ("torques_nm", "contacts_n", "comfort", "vibration"):
        for q, v in d[group].items():
            if isinstance(v, float) and "_sd" not in q and q != "all_inside_probability":  # that one is printed above
                sd = sds.get(q, d[group].get(sd_name(q)))
                # the trials' own index, interpolated: not the sampled drivers' above (a walkthrough read two disagreeing)
                what = "  (the stored trials' index, interpolated; its sd spreads over the trials)" \
                    if q == "discomfort_index" else ""
                print(f"  {q:32s} {_pm(v, sd, 9, 2)}{what}")
    for note in d.get("notes") or ():
        print(f"note: {note}")
    print("nearest measured subjects: " + "; ".join(
        f"{s['name']} ({s['sex']}, {s['stature_m']:.2f} m, {s['mass_kg']:.0f} kg)" for s in d["nearest_subjects"]))


def _print_population(table: "pd.DataFrame", counts: dict) -> None:
    from posture.quality import reasons_text

    where = "inside and outside" if counts["include_extrapolated"] else "inside"
    left_out = f": {reasons_text(counts['excluded_reasons'][:3]).rstrip('.')}" if counts["n_excluded"] else ""
    print(f"{counts['n_bodies']} bodies ({counts['n_excluded']} implausible bodies left out{left_out}); "
          f"{counts['n_extrapolated']} ({counts['n_extrapolated'] / max(counts['n_bodies'], 1):.0%}) lie outside the "
          f"measured subjects (extrapolated); shares are over the {counts['n_counted']} bodies {where} "
          f"{'(--include-extrapolated)' if counts['include_extrapolated'] else '(--include-extrapolated counts the others)'}")
    print("share_inside: expected share of drivers inside the comfort range (each body's predictive distribution)")
    print(table.to_string(index=False, float_format=lambda v: f"{v:.3g}"))


def _build(args: argparse.Namespace) -> int:
    import kb
    from kb.builder import build_per_task
    from posture.package import load_package

    package = None if args.package is None else load_package(args.package)
    if args.per_task:
        reports = build_per_task(args.results, args.out, include_poor=args.include_poor, package=package)
        for r in reports:
            print("\n".join(r.lines()))
        built = [r for r in reports if r.n_models]
        print(f"{len(built)} knowledge base(s), one per task: " + ", ".join(f"{r.out} ({r.task or 'no task'})" for r in built))
        return 0 if built else 2
    report = kb.build(args.results, args.out, task=args.task, include_poor=args.include_poor, package=package)
    print("\n".join(report.lines()))
    return 0


def run(args: argparse.Namespace) -> int:
    import kb

    if args.kb_command == "build":
        return _build(args)
    base = kb.open(args.kb)
    if args.kb_command == "query":
        d = base.query(stature_m=args.stature, mass_kg=args.mass, sex=args.sex).to_dict(0)
        if args.json:
            print_json(d)
        else:
            _print_query(d)
    elif args.kb_command == "population":
        bodies = kb.read_anthropometry(args.anthropometry, sex=args.sex)
        for note in bodies.attrs.get("notes", []):
            print(f"note: {note}", file=sys.stderr)
        table, counts = kb.accommodation(base, bodies, source=args.comfort_source,
                                         include_extrapolated=args.include_extrapolated)
        if args.json:
            print_json({"counts": counts, "rows": table})
        else:
            _print_population(table, counts)
    else:
        table = kb.validate(base, truth=args.truth)  # a path (read by kb.validation.read_truth) or None
        if args.json:
            print_json(table)
        else:
            print("nested leave-one-subject-out (each subject predicted by a knowledge base built without it); "
                  "coverage_90: share of held-out subjects inside their 90 % interval (target 0.90)")
            _print_table(table, False)
    return 0
