"""``posture vibration evaluate|stht|fit``: ISO 2631-1 evaluation and the 5-DOF seated model."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from posture.jsonify import print_json

#: keys of every per-axis and combined block of ``evaluate --json``: attributes of ``iso2631.Iso2631Result``
#: (``rms_ms2`` is its ``aw_ms2``)
EVALUATE_KEYS = ("rms_ms2", "vdv_ms175", "mtvv_ms2", "crest_factor", "comfort")


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="vibration_command", metavar="ACTION", required=True)

    e = sub.add_parser("evaluate", help="ISO 2631-1 weighted r.m.s., VDV, MTVV, crest factor, comfort of a CSV")
    e.add_argument("accel", type=Path, metavar="ACCEL.csv", help="time_s and one or more of x_ms2, y_ms2, z_ms2")
    e.add_argument("--weighting", help="weighting of the evaluated axes (default Wd for x, y and Wk for z)")
    e.add_argument("--axis", choices=("x", "y", "z"), help="evaluate this axis only (default: every axis in the file)")
    e.add_argument("--context", choices=("comfort", "health"), default="comfort",
                   help="k factors of the combined value: comfort 1/1/1, health 1.4/1.4/1")
    e.add_argument("--running", choices=("linear", "exponential"), default="linear",
                   help="running r.m.s. for MTVV: ISO 2631-1 Eq. 2 (linear) or Eq. 3 (exponential), tau = 1 s")
    e.add_argument("--exposure-h", type=float, metavar="H", help="daily exposure (h): also print A(8)")
    e.add_argument("--json", action="store_true", help="print JSON")
    e.set_defaults(_action=_evaluate)

    s = sub.add_parser("stht", help="transfer functions and resonances of the 5-DOF model of a body")
    _body_arguments(s, required=True)
    s.add_argument("--fmin", type=float, default=0.5, metavar="HZ", help="lowest frequency, Hz")
    s.add_argument("--fmax", type=float, default=20.0, metavar="HZ", help="highest frequency, Hz")
    s.add_argument("--points", type=int, default=60, help="number of log-spaced frequencies")
    s.add_argument("--quantity", choices=("acceleration", "velocity", "displacement"), default="acceleration",
                   help="response per unit seat acceleration (acceleration = transmissibility)")
    out = s.add_mutually_exclusive_group()
    out.add_argument("--json", action="store_true", help="print JSON")
    out.add_argument("--csv", action="store_true", help="print the curves as CSV")
    s.add_argument("--accel-rms", type=float, metavar="A",
                   help="r.m.s. seat magnitude, m/s^2 (0.25-2.0): the body softens as measured people do "
                   "(default: the ISO 5982 condition the model was identified on, taken as 1 m/s^2)")
    s.add_argument("--plot", type=Path, metavar="FILE",
                   help="write a PNG of magnitude and phase, with the ISO 5982 mean and the head at 0.25-2 m/s^2")
    s.set_defaults(_action=_stht)

    f = sub.add_parser("fit", help="identify k and c from a measured transmissibility CSV")
    f.add_argument("measured", type=Path, metavar="MEASURED.csv",
                   help="frequency_hz, magnitude [, phase_deg, output, condition, accel_rms_ms2, stature_m, mass_kg]; "
                   "output: head_z (default), torso_z, lower_torso_z, leg_l_z, leg_r_z, apparent_mass (kg, all "
                   "base links), apparent_mass_seat (kg, seat pan)")
    _body_arguments(f, required=False)
    f.add_argument("--asymmetric", action="store_true",
                   help="fit the right leg's k5, c5 apart from the left's (default: tied, k5 = k4, c5 = c4)")
    f.add_argument("--starts", type=int, default=8, help="number of optimiser starts")
    f.add_argument("--seed", type=int, default=0, help="seed of the extra starts")
    f.add_argument("--json", action="store_true", help="print JSON (parameters, uncertainty, residuals, curves)")
    f.add_argument("--plot", type=Path, metavar="FILE", help="write a PNG of measured and fitted curves")
    f.set_defaults(_action=_fit)


def _body_arguments(p: argparse.ArgumentParser, *, required: bool) -> None:
    p.add_argument("--stature", type=float, required=required, metavar="M", help="stature, m")
    p.add_argument("--mass", type=float, required=required, metavar="KG", help="body mass, kg")
    p.add_argument("--sex", default="male", help="female or male (default male)")
    p.add_argument("--population", choices=("deleva", "chinese"), default="deleva",
                   help="segment masses: de Leva 1996 (general population, default) or GB/T 17245-2004 (Chinese adults)")


def run(args: argparse.Namespace) -> int:
    return int(args._action(args) or 0)


def _evaluate(args: argparse.Namespace) -> int:
    from posture.vibration import iso2631

    if args.exposure_h is not None and not 0 < args.exposure_h <= 24:
        from skeletons.errors import VibrationError

        raise VibrationError(f"--exposure-h {args.exposure_h:g}: the daily exposure is in hours, more than 0 and at most 24.")
    signals, fs = iso2631.read_accel_csv(args.accel)
    if args.axis is not None:
        if args.axis not in signals:
            from skeletons.errors import VibrationError

            raise VibrationError(f"{args.accel}: no {args.axis}_ms2 column (has {', '.join(signals)}). Pick --axis {'/'.join(signals)}.")
        signals = {args.axis: signals[args.axis]}
    weightings = {ax: args.weighting for ax in signals} if args.weighting else None
    if args.weighting and args.weighting not in iso2631.WEIGHTINGS:
        from skeletons.errors import VibrationError

        raise VibrationError(f"--weighting {args.weighting}: unknown. Use one of {', '.join(iso2631.WEIGHTINGS)}.")
    if args.weighting == "We":  # a walkthrough: We on z_ms2 printed m/s^2 and a comfort label
        from skeletons.errors import VibrationError

        raise VibrationError(f"--weighting We: ISO 2631-1's weighting of rotational vibration (rx, ry, rz, in rad/s^2); "
                             f"{args.accel}'s {', '.join(f'{a}_ms2' for a in signals)} are linear accelerations. Use Wk "
                             "(z) or Wd (x, y), or leave --weighting out.")
    results = iso2631.evaluate_axes(signals, fs, weightings=weightings, context=args.context, method=args.running,
                                    where=str(args.accel))
    used = {**iso2631.AXIS_WEIGHTING, **(weightings or {})}
    blocks = {name: {k: getattr(r, k) for k in EVALUATE_KEYS} | ({"weighting": used[name]} if name in used else {})
              for name, r in results.items()}
    out = {"file": str(args.accel), "fs_hz": fs, "duration_s": len(next(iter(signals.values()))) / fs,
           "context": args.context, "k": iso2631.k_factors(args.context), **blocks}
    if args.exposure_h is not None:
        out["daily_exposure"] = iso2631.daily_exposure(
            {ax: results[ax].aw_ms2 for ax in signals}, args.exposure_h * 3600.0,
            vdv_by_axis={ax: results[ax].vdv_ms175 for ax in signals}, measured_s=out["duration_s"])
    notes = []  # on stderr, and in --json's "notes" (a walkthrough: a script got inflated values with no flag)
    if args.context == "health":
        notes.append("no comfort label under --context health: ISO 2631-1's comfort scale (Annex C) is not its health "
                     "guidance (Annex B); the axis with the highest k a_w governs, and --exposure-h gives A(8) against "
                     "Directive 2002/44/EC's action and limit values")
    elif args.weighting and not iso2631.comfort_applies(args.weighting):
        notes.append(f"no comfort label for {args.weighting} ({iso2631.weighting_use(args.weighting)}): ISO 2631-1's "
                     "comfort scale (Annex C) is read here for the principal Wk and Wd only; the others need k factors "
                     "this project has not checked (data/reference/iso2631_evaluation_constants.csv)")
    for name, x in signals.items():
        mean = float(x.mean())
        # beside the signal's own spread: a mean of 3.6 in a 500 m/s^2 signal is no offset (a walkthrough)
        if abs(mean) > OFFSET_NOTE_MS2 and abs(mean) > OFFSET_SHARE_OF_SD * float(x.std()):
            notes.append(f"the {name} signal's mean is {mean:.3g} m/s^2: gravity or a sensor offset left in? "
                         "ISO 2631-1 weights the vibration about zero; an offset makes the weighting filter ring at the "
                         "start, which inflates the r.m.s., the VDV, the MTVV and the crest factor. Subtract the mean "
                         "(or 9.81 m/s^2 on z) first.")
    for name, b in blocks.items():
        if name != "combined" and b["rms_ms2"] > IMPLAUSIBLE_RMS_MS2:
            notes.append(f"weighted r.m.s. {b['rms_ms2']:.4g} m/s^2 on {name}: no seat vibrates like that (over "
                         f"{IMPLAUSIBLE_RMS_MS2:g} m/s^2; ISO 2631-1's comfort scale ends at 2 m/s^2); check that the "
                         "column is in m/s^2, not mm/s^2 or raw counts.")
    for note in notes:
        print(f"note: {args.accel}: {note}", file=sys.stderr)
    out["notes"] = notes
    if args.json:
        print_json(out)
        return 0
    print(f"{args.accel}: {out['duration_s']:.1f} s at {fs:g} Hz, {args.context} k factors")
    print(f"{'axis':<9}{'W':<4}{'rms_ms2':>11}{'vdv_ms175':>12}{'mtvv_ms2':>11}{'crest':>8}  comfort")
    for name, b in blocks.items():
        print(f"{name:<9}{b.get('weighting', ''):<4} {_cell(b['rms_ms2'], 10)} {_cell(b['vdv_ms175'], 11)} "
              f"{_cell(b['mtvv_ms2'], 10)} {_cell(b['crest_factor'], 7, 2)}  {b['comfort'] or 'n/a'}")
    if "daily_exposure" in out:
        d = out["daily_exposure"]
        print(f"A(8) = {d['a8_ms2']:.3f} m/s^2 ({d['governing_axis']} axis); action value exceeded: "
              f"{d['above_action_value']}, limit value exceeded: {d['above_limit_value']}")
    return 0


#: a weighted r.m.s. above this (m/s^2, about 5 g) is not a seat's vibration but a unit error (project choice)
IMPLAUSIBLE_RMS_MS2 = 50.0
#: a signal whose mean is beyond this (m/s^2) carries gravity or an offset (project choice: a seat's vibration
#: is about zero, and an accelerometer's offset after calibration is well under it)
OFFSET_NOTE_MS2 = 0.5
#: ... and beyond this share of its standard deviation (project choice)
OFFSET_SHARE_OF_SD = 0.1


def _cell(value, width: int, decimals: int = 4) -> str:
    """A number of the evaluate table in its column: 'n/a' where undefined (the crest factor of an axis that
    does not move), 4 significant digits when it would not fit (the columns ran together at 1e5 m/s^2)."""
    import math

    if value is None or not math.isfinite(value):
        return f"{'n/a':>{width}}"
    text = f"{value:.{decimals}f}"
    return f"{text if len(text) <= width else f'{value:.4g}':>{width}}"


def _model(args: argparse.Namespace, accel_rms_ms2: float | None = None):
    from posture.vibration import FiveDOF
    from posture.vibration.fivedof import DEFAULT_SUBJECT
    from skeletons.types import Subject

    if (args.stature is None) != (args.mass is None):
        from skeletons.errors import VibrationError

        raise VibrationError("--stature and --mass go together. Give both, or neither for the default adult.")
    body = DEFAULT_SUBJECT if args.stature is None else Subject(args.stature, args.mass, args.sex)
    subject = Subject(body.stature_m, body.mass_kg, body.sex, name=body.name, population=args.population)
    return FiveDOF.for_subject(subject, accel_rms_ms2=accel_rms_ms2)


#: ``stht``'s magnitude columns, ``<mass>_mag<suffix>``: |body / seat acceleration| is a ratio (no unit), the
#: velocity's is in s and the displacement's in s^2
MAGNITUDE_UNIT_SUFFIX = {"acceleration": "", "velocity": "_s", "displacement": "_s2"}

#: magnitudes (m/s^2 r.m.s.) drawn by ``stht --plot`` beside the requested one
PLOT_MAGNITUDES_MS2 = (0.25, 0.5, 1.0, 2.0)


def _stht(args: argparse.Namespace) -> int:
    import numpy as np
    import pandas as pd

    from posture.vibration import biodynamics
    from skeletons.errors import VibrationError

    if not 0 < args.fmin < args.fmax or args.points < 2:
        raise VibrationError(f"--fmin {args.fmin} --fmax {args.fmax} --points {args.points}: need 0 < fmin < fmax, points >= 2.")
    if args.plot is not None:
        from posture.vibration.plots import check_plot_path

        check_plot_path(args.plot)
    if args.accel_rms is not None:
        from posture.vibration.magnitude import check_magnitude

        check_magnitude(args.accel_rms, where="--accel-rms")
    model = _model(args, args.accel_rms)
    lo_kg, hi_kg = biodynamics.ISO5982_MASS_KG
    if args.mass is not None and not lo_kg <= args.mass <= hi_kg:  # docs/vibration_model.md; said, not silent
        edge = lo_kg if args.mass < lo_kg else hi_kg
        print(f"note: {args.mass:g} kg is outside ISO 5982's {lo_kg:g}-{hi_kg:g} kg: the stiffness and damping are "
              f"those of a {edge:g} kg body (the masses are this body's), and the comparison with the ISO 5982 mean is "
              "outside the standard's range.", file=sys.stderr)
    f = np.geomspace(args.fmin, args.fmax, args.points)
    H = model.frequency_response(f, args.quantity)
    apm = model.apparent_mass(f)
    res = model.resonances(min(args.fmin, 0.5), max(args.fmax, 30.0))
    table = pd.DataFrame({"frequency_hz": f})
    suffix = MAGNITUDE_UNIT_SUFFIX[args.quantity]  # the unit in the column's name, as every results table has it
    for i, m in enumerate(model.mass_names):
        table[f"{m}_mag{suffix}"] = np.abs(H[:, i])
        table[f"{m}_phase_deg"] = np.rad2deg(np.unwrap(np.angle(H[:, i])))
    table["apparent_mass_kg"] = np.abs(apm)
    table["apparent_mass_phase_deg"] = np.rad2deg(np.angle(apm))
    iso = biodynamics.iso5982_agreement(model)
    if args.plot is not None:
        _plot_stht(args, model)
    if args.csv:
        table.to_csv(sys.stdout, index=False, float_format="%.6g")
        return 0
    from posture.vibration.fivedof import UNITS
    from posture.vibration.magnitude import STANDARD_ACCEL_RMS_MS2

    out = {"model": model.name, "quantity": args.quantity, "population": args.population,
           "accel_rms_ms2": STANDARD_ACCEL_RMS_MS2 if args.accel_rms is None else args.accel_rms,
           "masses_kg": dict(model.masses), "params": dict(model.params), "units": dict(UNITS),
           "resonances": {m: {"freq_hz": r.frequency_hz, "peak": r.magnitude} for m, r in res.items()},
           "iso5982_head": {"relative_rms_magnitude": iso.relative_rms_magnitude, "rms_phase_deg": iso.rms_phase_deg,
                            "max_phase_deg": iso.max_phase_deg},
           "curves": table.to_dict(orient="list")}
    if args.json:
        print_json(out)
        return 0
    condition = " (the ISO 5982 condition, taken as 1 m/s^2 r.m.s.)" if args.accel_rms is None else ""
    print(f"{model.name}{condition}: masses " + ", ".join(f"{m} {v:.1f} kg" for m, v in model.masses.items()))
    print("  " + ", ".join(f"{p} {v:.4g} {UNITS[p]}" for p, v in model.params.items()))
    print("resonances (|body/seat acceleration| peak):")
    for m, (fr, pk) in res.items():
        print(f"  {m:<12} {fr:6.2f} Hz  peak {pk:5.2f}")
    print(f"head vs the ISO 5982 mean (0.5-20 Hz): {100 * iso.relative_rms_magnitude:.1f} % r.m.s. magnitude, "
          f"{iso.rms_phase_deg:.1f} deg r.m.s. phase")
    unit = {"acceleration": "-", "velocity": "s", "displacement": "s^2"}[args.quantity]
    print(f"|{args.quantity} / seat acceleration| ({unit}); --csv or --json for phases and apparent mass:")
    cols = ["frequency_hz", *(f"{m}_mag{suffix}" for m in model.mass_names), "apparent_mass_kg"]
    print(table[cols].to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    if args.plot is not None:
        print(f"plot: {args.plot}")
    return 0


def _plot_stht(args: argparse.Namespace, model) -> None:
    """The body's curves, the ISO 5982 mean and the head at the magnitudes of ``PLOT_MAGNITUDES_MS2``."""
    import numpy as np

    from posture.vibration import biodynamics
    from posture.vibration.plots import Overlay, plot_transmissibility

    lo, hi = biodynamics.ISO5982_BAND_HZ
    f_iso = np.geomspace(lo, hi, 200)
    overlays = [Overlay("ISO 5982 mean (head)", f_iso, biodynamics.iso5982_stht(f_iso), "k--")]
    f = np.geomspace(args.fmin, args.fmax, 300)
    for i, a in enumerate(PLOT_MAGNITUDES_MS2):
        head = _model(args, a).transmissibility(f)[:, model.mass_names.index("head")]
        overlays.append(Overlay(f"head at {a:g} m/s2", f, head, f"C{i + 5}:"))
    plot_transmissibility(args.plot, model, fmin_hz=args.fmin, fmax_hz=args.fmax, overlays=overlays)


def _fit(args: argparse.Namespace) -> int:
    import pandas as pd

    from posture.vibration import identify
    from posture.vibration.fivedof import SYMMETRIC_LEGS
    from posture.vibration.identify import check_measurement, parameter_unit
    from posture.vibration.measurement import unit_notes, with_magnitude_conditions
    from skeletons.errors import VibrationError

    if args.starts < 1:  # said here, not as identify's n_starts (a walkthrough)
        raise VibrationError(f"--starts {args.starts}: give at least 1 optimiser start (default 8).")
    if args.plot is not None:
        from posture.vibration.plots import check_plot_path

        check_plot_path(args.plot)
    try:
        measured = pd.read_csv(args.measured, comment="#")  # a source line may head the file, as in data/reference
    except (OSError, ValueError) as exc:
        from posture.io.separators import reading_error

        raise VibrationError(f"{args.measured}: cannot read as CSV ({reading_error(exc)}). Give frequency_hz and "
                             "magnitude columns.") from exc
    measured = with_magnitude_conditions(measured, str(args.measured))
    if {"frequency_hz", "magnitude"} <= set(measured.columns):
        for note in unit_notes(measured, str(args.measured)):
            print(f"note: {note}", file=sys.stderr)
    body = (measured[["stature_m", "mass_kg"]].drop_duplicates() if {"stature_m", "mass_kg"} <= set(measured.columns)
            else None)  # the file's own body, when it gives one
    if body is not None and args.stature is not None and len(body) == 1:
        h, m = (float(pd.to_numeric(body.iloc[0, i], errors="coerce")) for i in (0, 1))
        if abs(h - args.stature) > 1e-6 or abs(m - args.mass) > 1e-6:
            print(f"note: {args.measured}: the file's body ({h:g} m, {m:g} kg) is overridden by --stature "
                  f"{args.stature:g} --mass {args.mass:g}.", file=sys.stderr)
    if body is not None and args.stature is None and args.mass is None:
        if len(body) != 1:
            raise VibrationError(f"{args.measured}: rows of {len(body)} different bodies (stature_m, mass_kg). "
                                 "Fit one body at a time, or pass --stature and --mass.")
        args.stature, args.mass = float(body.iloc[0, 0]), float(body.iloc[0, 1])
    model = _model(args)
    check_measurement(measured, model, where=str(args.measured), first_row=2)  # the file's rows, header row 1
    try:
        result = identify(model, measured, n_starts=args.starts, seed=args.seed,
                          tie=None if args.asymmetric else SYMMETRIC_LEGS)
    except VibrationError as exc:
        raise VibrationError(f"{args.measured}: {exc}") from exc
    if args.plot is not None:
        from posture.vibration.plots import plot_transmissibility

        f = measured["frequency_hz"]
        plot_transmissibility(args.plot, result.model, fmin_hz=float(f.min()), fmax_hz=float(f.max()),
                              measured=result.curves, title=f"{args.measured.name}: measured vs fitted")
    if args.json:
        print_json({"file": str(args.measured), "model": model.name, **result.to_dict(), "curves": result.curves})
        return 0
    given = ("as given" if args.stature is not None else
             "the default adult: pass --stature and --mass, or give the file stature_m and mass_kg columns")
    print(f"{args.measured}: {len(result.curves)} points, outputs {', '.join(dict.fromkeys(result.curves['output']))}; "
          f"rms residual {result.rms_residual:.4f} (of the complex response: transmissibility, or apparent mass per kg "
          f"of the body; best of {len(result.start_costs)} starts)")
    print(f"body: {model.name} ({given})")
    for p, v in result.params.items():
        unit = parameter_unit(result.model, p)
        notes = [f"= {SYMMETRIC_LEGS[p]}"] if p in SYMMETRIC_LEGS and not args.asymmetric else []
        notes += ["at bound"] if p in result.at_bound else []
        notes += ["not determined by these outputs"] if not result.determined.get(p, True) else []
        print(f"  {p:<4} {v:12.6g} {unit:<6} +- {result.std[p]:.3g} {unit}" + (f"  ({'; '.join(notes)})" if notes else ""))
    if result.undetermined:
        print(f"not determined (a factor of 2 either way fits within the residual, at least 1 %): "
              f"{', '.join(result.undetermined)}; measure more outputs (torso, lower torso, legs, seat apparent mass) "
              "to pin them")
    print(result.residuals.to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    if args.plot is not None:
        print(f"plot: {args.plot}")
    return 0
