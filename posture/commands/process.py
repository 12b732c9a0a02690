"""``posture process CAPTURE --stature M --mass KG --sex female|male --out DIR``: one trial.

The result and its status go to stdout; warnings and the status reasons to stderr. Exit status:
0 for an ``ok`` or ``poor`` trial, 1 for a ``failed`` one (its folder is still written, to be looked
at), 2 for an input that cannot be processed (nothing written, a previous result kept).
"""
from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from ..moment_sense import l5s1_sense


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("capture", type=Path, help="capture file of the trial (C3D or TRC)")
    parser.add_argument("--stature", type=float, required=True, metavar="M", help="stature, m (e.g. 1.75)")
    parser.add_argument("--mass", type=float, required=True, metavar="KG", help="body mass, kg")
    parser.add_argument("--sex", required=True, help="female or male")
    parser.add_argument("--name", default=None, help="subject name (default: the capture's stem)")
    parser.add_argument("--static", type=Path, help="static trial of the subject, to personalise the skeleton")
    parser.add_argument("--grf", type=Path, metavar="MOT|C3D",
                        help="measured ground reaction forces: an OpenSim GRF .mot or a C3D with force plates")
    parser.add_argument("--inertia", type=Path, metavar="JSON",
                        help="the subject's segment masses and centres of mass calibrated on trials with force plates "
                             "('posture calibrate'); default the anthropometric tables'")
    parser.add_argument("--hips-from", action="append", type=Path, default=[], metavar="TRIAL",
                        help="a motion trial of the subject (repeatable; the capture itself may be one) to locate the "
                             "hips' placement on the pelvis on (each hip with its leg, posture.hip_centres; needs --static) "
                             "before the fit; default the static trial's hips")
    parser.add_argument("--reference-seat", type=Path, metavar="CSV",
                        help="seat acceleration (time_s, z_ms2) for the vibration indices; default: the bundled road signal")
    parser.add_argument("--cutoff-hz", type=float, default=6.0,
                        help="low-pass cut-off of the joint coordinates before inverse dynamics (default 6 Hz)")
    parser.add_argument("--wheel", action="store_true", help="the hands hold a steering wheel")
    parser.add_argument("--package", type=Path, metavar="NAME|FILE",
                        help="vehicle package the capture sat in ('sedan', 'suv' or a JSON/YAML file), vehicle frame; default: seat estimated from the capture")
    parser.add_argument("--up-axis", default=None, metavar="AXIS",
                        help="the captures' up axis (x, y, z, -y, ...) when the reader's guess is wrong")
    parser.add_argument("--forward-axis", default=None, metavar="AXIS",
                        help="the file's axis the subject faces (x, -x, z, ...) when the reader cannot find it: "
                             "without ASIS/PSIS markers or walking it keeps the file's +x (the reader's notes say which); "
                             "write a negative one as --forward-axis=-x")
    parser.add_argument("--units", default=None, choices=("mm", "cm", "m", "in"),
                        help="the capture's length unit when its file states none or a wrong one "
                             "(a file whose stated unit its markers contradict fails until this confirms it)")
    parser.add_argument("--seated", choices=("auto", "all"), default="auto",
                        help="auto: detect the seated frames; all: every frame is seated (legs not measured)")
    parser.add_argument("--task", default=None, help="what the subject did, e.g. 'driving (sedan)' (kept in summary.json; "
                        "the quality gate checks the share of seated frames against it)")
    parser.add_argument("--gate", type=Path, metavar="CSV",
                        help="quality-gate limits (criterion,value rows over data/reference/quality_gate.csv; docs/quality.md)")
    parser.add_argument("--girdle", choices=("auto", "on", "off"), default="auto",
                        help="shoulder girdle (scapulae turning about the sternoclavicular joints, carrying the "
                             "acromion markers): auto = when the capture's acromion markers move against its "
                             "thorax markers (arms overhead) or the static trial, else the capture, has scapula "
                             "cluster markers (docs/quality.md)")
    parser.add_argument("--comfort-source", default="consensus",
                        help="comfort ranges: consensus (rows read in a source; default), consensus_all (recalled rows "
                             "too), a source name or a CSV (docs/comfort.md)")
    parser.add_argument("--out", type=Path, required=True,
                        help="results folder of the trial (rerun: replaced; a folder holding another capture's results "
                             "is refused)")


def run(args: argparse.Namespace) -> int:
    from skeletons.types import GIRDLE_CHOICES, Subject

    subject = Subject(args.stature, args.mass, args.sex, name=args.name or args.capture.stem)  # fail fast
    from posture.process import process_trial, warm_up
    from posture.results import refuse_another_trial

    from posture.process import existing_file

    refuse_another_trial(args.out, capture=existing_file(args.capture, "capture"))  # a mistyped capture says so first
    from posture.comfort import load_ranges

    load_ranges(args.comfort_source)  # a wrong source fails now, not after the fit
    warm_up()  # imports, the IK kernel, the imported objects out of the collector's passes

    from posture.process import NOTE_PREFIX, AnalysisWarning

    with warnings.catch_warnings():  # printed below from the summary, once, as 'warning:' lines
        warnings.simplefilter("ignore", AnalysisWarning)
        s = process_trial(args.capture, subject, static=args.static, grf=args.grf, out_dir=args.out,
                          cutoff_hz=args.cutoff_hz, wheel=args.wheel, task=args.task, reference_seat=args.reference_seat,
                          up_axis=args.up_axis, forward_axis=args.forward_axis, units=args.units, seated=args.seated, package=args.package, gate=args.gate,
                          girdle=GIRDLE_CHOICES[args.girdle], inertia=args.inertia, hips_from=args.hips_from,
                          comfort_source=args.comfort_source)
    med = s["angles_seated_median_deg"]
    shown = ", ".join(f"{k} {med[k]:.1f}" for k in ("trunk_inclination", "trunk_thigh_l", "knee_l", "knee_r")
                      if med.get(k) is not None)
    l5s1 = s["torques_seated_median_nm"].get("torque_l5s1_nm")
    print(f"{s['trial']}: {s['status']}; {s['frames']} frames, {s['seated_frames']} seated ({s['seated_source']}); "
          f"marker RMS {s['marker_rms_m'] * 100:.2f} cm, max {s['marker_max_m'] * 100:.2f} cm")
    hips = s.get("hips")
    if hips:
        moved = ", ".join(f"hip_{k} {1000 * sum(x * x for x in v) ** 0.5:.1f} mm" for k, v in hips["shift_m"].items())
        print(f"hips located on {hips['frames']} frames: {moved}; the static trial's marker RMS "
              f"{1000 * hips['static_rms_before_m']:.1f} -> {1000 * hips['static_rms_after_m']:.1f} mm (the legs moved with them)")
    inertia = s.get("inertia")
    if inertia:
        print(f"segment masses from {inertia['file']} (calibrated on force plates): the body weighs "
              f"{inertia['mass_kg']:.1f} kg, the tables' {inertia['table_mass_kg']:.1f}")
    if shown:
        print(f"seated median angles (deg): {shown}")
    index = s["comfort"].get("discomfort_index")
    if l5s1 is not None:
        print(f"seated median L5/S1 moment {l5s1:.1f} N m ({l5s1_sense(l5s1)})"
              + ("" if index is None else f"; discomfort index {index:.3f}"))
    shares = {k: v for k, v in (s.get("contact_shares_seated") or {}).items() if k in ("pan", "backrest", "feet", "wheel") and v is not None}
    if shares:
        print(f"seat ({s['seat']['source']}): seated contact force / body weight (magnitudes; friction and a backrest can take "
              "the sum past 100 %): " + ", ".join(f"{k} {v:.0%}" for k, v in shares.items()))
    from posture.results import written_to

    folder = written_to(args.out, s["status"])
    print(f"results: {folder}/ ({', '.join(s['files'])})")
    if folder != Path(args.out):
        print(f"note: {args.out} holds a finished usable result, kept; this failed one is in {folder}.",
              file=sys.stderr)
    for w in s["warnings"]:  # the reader's notes say what it did: notes, not warnings
        print(f"{'note' if w.startswith(NOTE_PREFIX) else 'warning'}: {w}", file=sys.stderr)
    n_failed = (s.get("quality") or {}).get("failed_reasons", len(s["status_reasons"]) if s["status"] == "failed" else 0)
    for i, reason in enumerate(s["status_reasons"]):  # each with its criterion's level: failed ones first
        print(f"{'failed' if i < n_failed else 'poor'}: {reason}", file=sys.stderr)
    return 1 if s["status"] == "failed" else 0
