"""``posture predict --stature M --mass KG --sex S --package FILE [--json] [--out DIR]``."""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from ..moment_sense import l5s1_sense  # one home for the words of the sign (the viewer prints them too)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--stature", type=float, required=True, metavar="M", help="stature, m (e.g. 1.75)")
    parser.add_argument("--mass", type=float, required=True, metavar="KG", help="body mass, kg")
    parser.add_argument("--sex", required=True, help="female or male")
    parser.add_argument("--package", type=Path, required=True, metavar="NAME|FILE",
                        help="vehicle package: 'sedan', 'suv' (bundled) or a package JSON/YAML file")
    parser.add_argument("--name", default="subject", help="subject name")
    parser.add_argument("--comfort-source", default="consensus",
                        help="comfort ranges: consensus (rows read in a source), consensus_all (recalled rows too), a source name or a CSV (default consensus)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    parser.add_argument("--out", type=Path, help="write the posture as a results folder (like posture process; "
                        "a folder holding another trial's results is refused)")


def _l5s1_lines(signed_nm: float | None, l5s1: dict) -> list[str]:
    """The L5/S1 moment with its sign named, against the action limit (its magnitude is compared),
    and why the limit is what it is (``posture.comfort.l5s1_limits``: a walkthrough's 110 kg man got
    a lower limit than a 55 kg woman, unexplained)."""
    from skeletons.datafiles import read_reference

    signed = signed_nm is not None and math.isfinite(signed_nm)
    moment = f"{signed_nm:.1f} N m ({l5s1_sense(signed_nm)})" if signed else f"|{l5s1['moment_nm']:.1f}| N m"
    consts = read_reference("niosh_l5s1.csv").set_index("quantity")["value"]
    return [f"L5/S1 moment {moment} = {l5s1['share_of_action_limit'] * 100:.0f} % of the "
            f"NIOSH-style action limit ({l5s1['action_limit_nm']:.0f} N m)",
            f"  limit = ({float(consts['action_limit_compression']):.0f} N compression limit - "
            f"{l5s1['upper_body_weight_n']:.0f} N upper-body weight) x {float(consts['erector_moment_arm']):g} m "
            "back-muscle arm: the heavier the upper body, the lower the limit"]


def _report(summary: dict, table: list[dict]) -> str:
    """The text shown on screen: constraints, the 20 angles with comfort, main torques."""
    pred, comfort = summary["prediction"], summary["comfort"]
    lines = [f"{summary['subject']['name']} in {pred['package']}: H-point {[round(float(v), 3) + 0.0 for v in pred['h_point_m']]} m, "
             f"{pred['seat_travel_fraction'] * 100:.0f} % of the seat travel (0 front, 100 rear)",
             f"eye point {[round(float(v), 3) + 0.0 for v in pred['eye_point_m']]} m; torso recline (hip-to-eye from vertical) "
             f"{pred['hip_to_eye_deg']:.1f} deg (Park et al. 2016 for this body and package, plus the driver's preference)"]
    lines.append("constraints unmet: " + (", ".join(pred["unmet"]) if pred["unmet"] else "none"))
    lines.append(f"{'angle':<22}{'deg':>8}  {'range':>11}  verdict")
    ranges = {r["angle"]: r for r in table}
    for name, value in summary["angles_seated_median_deg"].items():
        v = "     n/a" if value is None else f"{value:8.1f}"
        r = ranges[name]
        span = "" if r["low_deg"] != r["low_deg"] else f"{r['low_deg']:g}-{r['high_deg']:g}"
        score = "" if r["discomfort_score"] != r["discomfort_score"] else f" (score {r['discomfort_score']:.2f})"
        lines.append(f"{name:<22}{v}  {span:>11}  {r['verdict']}{score}")
    tau = summary["torques_seated_median_nm"]
    main = [k for k in ("torque_l5s1_nm", "torque_hip_flexion_l_nm", "torque_knee_angle_r_nm",
                        "torque_arm_flex_r_nm") if k in tau]
    lines.append("torques (N m, net muscle moments; + turns as the coordinate's + does, L5/S1 + = flexor): "
                 + ", ".join(f"{k} {tau[k]:.1f}" for k in main))
    l5s1 = comfort.get("l5s1")
    if l5s1:
        lines += _l5s1_lines(tau.get("torque_l5s1_nm"), l5s1)
    index = comfort["discomfort_index"]
    lines.append(f"discomfort index {index:.3f}; worst: {', '.join(comfort['worst_joints']) or 'none'}; "
                 f"RULA grand score {comfort['rula_grand_score']}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:

    from skeletons.types import Subject

    from ..jsonify import print_json
    from ..package import load_package
    from ..predict import predict_posture, prediction_result
    from ..results import refuse_another_trial, write_results

    subject = Subject(args.stature, args.mass, args.sex, name=args.name)
    package = load_package(args.package)
    prediction = predict_posture(subject, package, source=args.comfort_source)
    result = prediction_result(prediction)
    if args.out is not None:
        refuse_another_trial(args.out, capture=None, subject=subject, trial=result.summary.get("trial"))
        summary = write_results(result, args.out)
    else:  # nothing written: the document keeps its keys, with no file in its list
        summary = {**result.to_dict(), "files": []}
    for note in prediction.notes:
        print(f"posture: note: {note}", file=sys.stderr)
    if args.json:
        print_json(summary)
    else:
        print(_report(summary, prediction.comfort.to_dict("records")))
        if args.out is not None:
            print(f"results: {args.out}/ ({', '.join(summary['files'])})")
    return 0
