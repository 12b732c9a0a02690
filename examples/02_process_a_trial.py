"""Process one trial: capture -> personalised skeleton -> angles, torques, comfort -> results folder.

The steps of ``posture process``, one call each, on the bundled sit-to-stand trial of
AddBiomechanics' Subject4 (markers, static trial and force plates; data/mocap/SOURCES.md).

Features:

- ``skeleton_for``: the subject's skeleton, personalised on the static trial (which it remembers:
  ``analyse_trial`` checks that it is the trial's subject's, as ``posture process`` does)
- ``analyse_trial``: everything computed, nothing written (a ``TrialResult``); what the user should
  know comes as ``posture.AnalysisWarning`` warnings, the lines of the summary's ``warnings``
- ``write_results`` / ``read_results``: the results folder of docs/results.md (a folder holding
  another capture's results is refused)
"""
from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import posture
from posture import Subject
from skeletons.datafiles import data_path

SUBJECT4 = data_path("mocap/nimblephysics/data/grf/Subject4")


def main(out: Path = Path("out/examples/02_STS1")) -> None:
    subject = Subject(1.68, 62.6, "female", name="Subject4")  # the documented body, as data/demo/manifest_real.csv
    capture = posture.read_capture(SUBJECT4 / "MarkerData/STS1.trc")
    skeleton = posture.skeleton_for(subject, static=SUBJECT4 / "MarkerData/static1.trc")
    # the analysis: measured feet from the force plates, the seat estimated; its warnings shown as one line each
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", posture.AnalysisWarning)
        result = posture.analyse_trial(capture, skeleton, grf=SUBJECT4 / "ID/STS1_grf.mot", task="sit-to-stand")
    for w in caught:
        print(f"warning: {w.message}")
    s = result.summary
    print(f"{s['trial']}: {s['frames']} frames, {s['seated_frames']} seated; marker RMS {1e3 * s['marker_rms_m']:.1f} mm; "
          f"{s['status']}, the static trial's marker distances {s['quality']['static_distance_change']:.0%} off")
    angles = s["angles_seated_median_deg"]
    print("seated median angles (deg): " + ", ".join(f"{a} {angles[a]:.1f}" for a in ("trunk_inclination", "knee_l", "knee_r")))
    print(f"L5/S1 moment {s['torques_seated_median_nm']['torque_l5s1_nm']:.1f} N m, "
          f"hip flexion torque (left) {s['torques_seated_median_nm']['torque_hip_flexion_l_nm']:.1f} N m")
    print(f"discomfort index {s['comfort']['discomfort_index']:.3f}, head resonance "
          f"{s['vibration']['resonance_hz']['head']:.2f} Hz")
    # the results folder, and reading it back as the viewer and the knowledge base do
    written = posture.write_results(result, out)
    back = posture.read_results(out)
    print(f"wrote {out}/: {', '.join(written['files'])}")
    print(f"read back: finished={back.finished}, q {back.q.shape}, missing {list(back.missing) or 'nothing'}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/examples/02_STS1"), help="results folder to write")
    main(ap.parse_args().out)
