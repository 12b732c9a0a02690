"""``process_trial`` and ``posture process`` on a real capture slice: every result file, its content."""
from __future__ import annotations

import hashlib
import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from _paths import MOCAP, ROOT, STS1
from posture.angle_names import ANGLE_COLUMNS, ANGLE_NAMES
from posture.io import read_capture, read_grf, read_mot, write_mot, write_trc
from posture.process import process_trial
from posture.torques import plates_at
from skeletons import Subject
from skeletons.errors import CaptureError

GRF = MOCAP / "nimblephysics/data/grf/Subject4/ID/STS1_grf.mot"
SUBJECT = Subject(1.80, 62.6, "male", name="S4")


def slice_with_grf(folder, start: int, stop: int):
    """Frames start:stop of STS1 as a TRC (lab axes) and the force plates of those frames in lab axes."""
    capture = read_capture(STS1)
    part = capture.frames(start, stop)
    trc = write_trc(folder / f"sts1_{start}.trc", part)
    time, plates = read_grf(GRF, rotation=np.array(capture.metadata["rotation"]))
    at = plates_at(time, plates, capture.time_s[start:stop])
    cols = {"time": capture.time_s[start:stop] - capture.time_s[start]}
    for p in at:
        for key, letter in (("force", "v"), ("point", "p"), ("moment", "m")):
            for i, ax in enumerate("xyz"):
                cols[f"{p['name']}_{letter}{ax}"] = p[key][:, i]
    grf = write_mot(folder / f"sts1_{start}_grf.mot", pd.DataFrame(cols), in_degrees=False)
    return trc, grf


@pytest.fixture(scope="module")
def processed(tmp_path_factory):
    folder = tmp_path_factory.mktemp("trial")
    trc, grf = slice_with_grf(folder, 0, 150)
    summary = process_trial(trc, SUBJECT, grf=grf, out_dir=folder / "out", task="sit-to-stand")
    return trc, folder / "out", summary


@pytest.mark.slow
def test_every_result_file_is_written_and_summary_last(processed):
    _, out, _ = processed
    # personalisation.json: the skeleton q belongs to, its markers where the fit registered them on the motion
    names = ["angles.csv", "torques.csv", "contacts.csv", "residuals.csv", "coordinates.mot", "q.npy",
             "markers.npz", "comfort.csv", "personalisation.json", "seat.json", "summary.json"]
    assert sorted(p.name for p in out.iterdir()) == sorted(names)
    last = max(out.iterdir(), key=lambda p: p.stat().st_mtime_ns)
    assert last.name == "summary.json"


@pytest.mark.slow
def test_the_task_is_kept_in_the_summary(processed):
    _, out, summary = processed
    assert summary["task"] == "sit-to-stand"
    assert json.loads((out / "summary.json").read_text())["task"] == "sit-to-stand"


def test_tables_have_the_contract_columns(processed):
    _, out, _ = processed
    angles = pd.read_csv(out / "angles.csv")
    assert list(angles.columns) == ["time_s", "seated", *ANGLE_COLUMNS] and len(angles) == 150
    assert set(angles["seated"].unique()) <= {0, 1}
    torques = pd.read_csv(out / "torques.csv")
    assert torques.columns[0] == "time_s" and "torque_l5s1_nm" in torques and "torque_knee_angle_l_nm" in torques
    # STS1 has no head or hand markers: the held neck and wrists give no torque, as they give no angle
    assumed = [c for c in torques if c.startswith(("torque_neck_", "torque_wrist_"))]
    assert len(assumed) == 7 and torques[assumed].isna().all().all()
    assert np.isfinite(torques.drop(columns=["time_s", *assumed]).to_numpy()).all()
    contacts = pd.read_csv(out / "contacts.csv")
    for c in ("seat_l", "seat_r", "thigh_l", "thigh_r", "foot_l", "foot_r"):
        assert {f"{c}_fx_n", f"{c}_fy_n", f"{c}_fz_n"} <= set(contacts.columns)
    assert "backrest_fx_n" not in contacts  # STS1's chair has no backrest, and the trunk never reclines on one
    residuals = pd.read_csv(out / "residuals.csv")
    assert list(residuals.columns[:3]) == ["time_s", "rms_m", "max_m"] and residuals.shape[1] == 3 + 51
    assert (residuals["max_m"] >= residuals["rms_m"]).all()
    mot = read_mot(out / "coordinates.mot")
    assert mot.attrs["in_degrees"] and {"pelvis_tx", "pelvis_tilt", "knee_angle_l"} <= set(mot.columns)
    q = np.load(out / "q.npy")
    assert q.shape == (150, 42)
    assert np.allclose(mot.iloc[:, 7:].to_numpy(), np.degrees(q[:, 7:]), atol=1e-6)  # joints in degrees
    # the pelvis origin in OpenSim's ground axes: tx forward, ty up, tz right (the lab's -y)
    assert np.allclose(mot[["pelvis_tx", "pelvis_ty", "pelvis_tz"]].to_numpy(), np.column_stack([q[:, 0], q[:, 2], -q[:, 1]]),
                       atol=1e-9)
    markers = np.load(out / "markers.npz")
    assert markers["positions_m"].shape == (150, 51, 3) and float(markers["rate_hz"]) == 100.0
    comfort = pd.read_csv(out / "comfort.csv")
    assert list(comfort["angle"]) == list(ANGLE_NAMES)


def test_summary_keys_and_values(processed):
    trc, out, summary = processed
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["frames"] == summary["frames"] == 150
    assert on_disk["capture"]["sha256"] == hashlib.sha256(trc.read_bytes()).hexdigest()
    assert on_disk["capture"]["rate_hz"] == 100.0 and on_disk["capture"]["format"] == "trc"
    assert on_disk["subject"] == {"name": "S4", "stature_m": 1.8, "mass_kg": 62.6, "sex": "male", "population": "deleva"}
    assert set(on_disk["angles_seated_median_deg"]) == set(ANGLE_NAMES)
    angles = pd.read_csv(out / "angles.csv")
    seated = angles["seated"] == 1
    assert on_disk["seated_frames"] == int(seated.sum()) > 50
    assert on_disk["angles_seated_median_deg"]["knee_l"] == pytest.approx(angles.loc[seated, "knee_l_deg"].median())
    residuals = pd.read_csv(out / "residuals.csv").iloc[:, 3:].to_numpy()
    assert on_disk["marker_max_m"] == pytest.approx(np.nanmax(residuals))
    assert on_disk["marker_rms_m"] == pytest.approx(np.sqrt(np.nanmean(residuals**2)))
    assert on_disk["torques_seated_median_nm"]["torque_l5s1_nm"] is not None
    assert on_disk["contacts_seated_median_n"]["seat_l_fz_n"] > 100
    assert on_disk["grf"]["sha256"] and "measured" in on_disk["contacts_source"]
    assert {"discomfort_index", "verdicts", "rula_grand_score"} <= set(on_disk["comfort"])
    assert set(on_disk["vibration"]["resonance_hz"]) == {"head", "torso", "lower_torso", "leg_l", "leg_r"}
    assert isinstance(on_disk["warnings"], list) and isinstance(on_disk["held_joints"], list)


def test_missing_and_corrupt_captures_are_clear_errors(tmp_path):
    with pytest.raises(CaptureError, match=r"nope.trc: capture file not found"):
        process_trial(tmp_path / "nope.trc", SUBJECT, out_dir=tmp_path / "a")
    bad = tmp_path / "bad.trc"
    bad.write_bytes(b"\x00\x01garbage that is not a capture\n" * 20)
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "summary.json").write_text("{}")  # a finished result survives a failed rerun
    with pytest.raises(CaptureError, match="bad.trc"):
        process_trial(bad, SUBJECT, out_dir=tmp_path / "b")
    assert (tmp_path / "b" / "summary.json").read_text() == "{}"
    with pytest.raises(CaptureError, match=r"caps: is a folder, not a capture file"):
        (tmp_path / "caps").mkdir()
        process_trial(tmp_path / "caps", SUBJECT, out_dir=tmp_path / "c")


@pytest.mark.slow
def test_cli_process_prints_a_summary_and_bad_input_is_one_line(tmp_path):
    trc, _ = slice_with_grf(tmp_path, 300, 380)
    run = lambda *a: subprocess.run([sys.executable, "-m", "posture", "process", *a], cwd=ROOT,  # noqa: E731
                                    capture_output=True, text=True, timeout=120)
    ok = run(str(trc), "--stature", "1.80", "--mass", "62.6", "--sex", "male", "--out", str(tmp_path / "o"))
    assert ok.returncode == 0, ok.stderr
    assert "80 frames" in ok.stdout and f"results: {tmp_path / 'o'}" in ok.stdout
    assert "warning:" not in ok.stdout and "warning: held near the neutral posture" in ok.stderr  # warnings: stderr
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["frames"] == 80
    knee = pd.read_csv(tmp_path / "o" / "comfort.csv").set_index("angle").loc["knee_l"]
    assert (knee["low_deg"], knee["high_deg"]) == (94.0, 136.0)  # the default: rows read in a source
    again = run(str(trc), "--stature", "1.80", "--mass", "62.6", "--sex", "male", "--comfort-source", "consensus_all",
                "--out", str(tmp_path / "o"))
    assert again.returncode == 0, again.stderr
    knee = pd.read_csv(tmp_path / "o" / "comfort.csv").set_index("angle").loc["knee_l"]
    assert (knee["low_deg"], knee["high_deg"]) == (97.0, 136.0) and "unverified" in knee["evidence"]
    bad = run(str(trc), "--stature", "180", "--mass", "62.6", "--sex", "male", "--out", str(tmp_path / "p"))
    assert bad.returncode == 2
    assert bad.stderr.strip().count("\n") == 0 and "stature_m=180.0 is outside" in bad.stderr


@pytest.mark.slow
def test_the_reference_seat_signal_can_be_set(tmp_path):
    from posture.vibration import iso2631

    trc, _ = slice_with_grf(tmp_path, 0, 60)
    t = np.arange(0, 20.0, 1 / 200.0)
    z = 1.5 * np.sin(2 * np.pi * 4.0 * t)
    seat = tmp_path / "seat.csv"
    pd.DataFrame({"time_s": t, "z_ms2": z}).to_csv(seat, index=False)
    s = process_trial(trc, SUBJECT, out_dir=tmp_path / "out", reference_seat=seat)
    vib = s["vibration"]
    assert vib["reference_signal"] == str(seat)
    assert vib["reference_aw_ms2"] == pytest.approx(iso2631.evaluate(z, 200.0, "Wk").aw_ms2, rel=1e-9)
    assert vib["reference_aw_ms2"] == pytest.approx(1.5 / np.sqrt(2) * abs(iso2631.weighting_response("Wk", [4.0])[0]),
                                                    rel=0.01)


@pytest.mark.slow
def test_every_frame_can_be_declared_seated_and_the_up_axis_given(tmp_path):
    trc, _ = slice_with_grf(tmp_path, 300, 340)  # standing up: not all of it is detected as seated
    s = process_trial(trc, SUBJECT, out_dir=tmp_path / "all", seated="all", up_axis="z")
    assert s["seated_frames"] == s["frames"] == 40
    assert not any("up axis" in w and "inferred" in w for w in s["warnings"])
    assert any("up axis +z as given" in w for w in s["warnings"])
    with pytest.raises(CaptureError, match="seated='sometimes'"):
        process_trial(trc, SUBJECT, out_dir=tmp_path / "bad", seated="sometimes")


@pytest.mark.slow
def test_analyse_trial_writes_nothing(tmp_path, monkeypatch):
    """The pure step: with the plates, the working folder and the inputs' folder are as they were, and
    no file anywhere is opened for writing while it runs."""
    import builtins
    import io as _io

    from posture.process import analyse_trial
    from posture.scale import skeleton_for

    inputs = tmp_path / "in"
    inputs.mkdir()
    trc, grf = slice_with_grf(inputs, 0, 60)
    skeleton = skeleton_for(SUBJECT)
    work = tmp_path / "cwd"
    work.mkdir()
    monkeypatch.chdir(work)
    before = {p: p.stat().st_mtime_ns for p in inputs.iterdir()}
    written = []
    for module, name in ((builtins, "open"), (_io, "open")):
        real = getattr(module, name)

        def watching(file, mode="r", *args, _real=real, **kwargs):
            if any(c in str(mode) for c in "wax+"):
                written.append(str(file))
            return _real(file, mode, *args, **kwargs)

        monkeypatch.setattr(module, name, watching)
    result = analyse_trial(read_capture(trc), skeleton, grf=grf, task="sit-to-stand")
    assert result.angles.shape[0] == 60 and result.summary["grf"]["file"] == str(grf)
    assert written == [] and list(work.iterdir()) == []
    assert {p: p.stat().st_mtime_ns for p in inputs.iterdir()} == before


def test_a_seated_lean_is_noted_past_half_the_seated_frames():
    from posture.process import _lean_note

    trunk = np.r_[np.full(60, -30.0), np.full(40, 5.0)]
    seated = np.ones(100, bool)
    note = _lean_note(trunk, seated)
    assert note == ["the trunk leans forward more than 20 deg on 60% of the seated frames (median -30 deg): the seated "
                    "medians describe that lean, not upright sitting. A rise may be among the frames found seated: "
                    "check them with 'posture view'; to summarise quiet sitting, trim the capture to it."]
    # frames declared seated (--seated all: a wheelchair racer) get no hint of a rise
    assert _lean_note(trunk, seated, found=False) == [note[0].split(" A rise")[0]]
    assert _lean_note(np.r_[np.full(50, -30.0), np.full(50, 5.0)], seated) == []  # exactly half: not more than half
    assert _lean_note(trunk, np.r_[np.zeros(30, bool), np.ones(70, bool)]) == []  # 30 of 70 lean: under half
    assert _lean_note(np.full(10, np.nan), np.ones(10, bool)) == []


@pytest.mark.slow
def test_cli_process_prints_each_warning_once_and_the_readers_notes_as_notes(tmp_path, capsys):
    """A walkthrough: the library now raises its analysis warnings; the command prints them from the summary, once,
    and the reader's notes ('capture: y-up->z-up') as notes, not warnings."""
    from posture.cli import main

    trc, _ = slice_with_grf(tmp_path, 300, 340)
    assert main(["process", str(trc), "--stature", "1.80", "--mass", "62.6", "--sex", "male",
                 "--out", str(tmp_path / "o")]) == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == len(set(err)), err
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    notes = [w for w in summary["warnings"] if w.startswith("capture: ")]
    assert notes and [l for l in err if l.startswith("note: capture: ")] == [f"note: {n}" for n in notes]
    assert [l for l in err if l.startswith("warning: ")] == [f"warning: {w}" for w in summary["warnings"] if w not in notes]
    assert any(l.startswith("warning: held near the neutral posture") for l in err)
    assert not any("AnalysisWarning" in l or l.startswith("posture: warning: sts1_300: ") for l in err)


def test_an_unnamed_subject_is_named_after_the_capture_but_not_in_a_batch(tmp_path, monkeypatch):
    """process_trial names Subject's default "subject" after the capture's stem, as 'posture process' does (a
    walkthrough: a knowledge base from a script's loop listed every subject as "subject"); a batch keeps its
    manifest's names, and the personalisation cache the name given."""
    import posture.process
    from posture.batch import read_manifest
    from posture.results import TrialResult

    names = []

    def analysed(capture, skeleton, **options):
        names.append(skeleton.subject.name)
        return TrialResult(summary={"trial": "t", "status": "ok"})

    monkeypatch.setattr(posture.process, "_analyse_trial", analysed)
    trc = write_trc(tmp_path / "walk_07.trc", read_capture(STS1).frames(0, 5))
    process_trial(trc, Subject(1.68, 62.6, "female"), out_dir=tmp_path / "a")
    process_trial(trc, Subject(1.68, 62.6, "female", name="S4"), out_dir=tmp_path / "b")
    (tmp_path / "m.csv").write_text(f"capture,subject,stature_m,mass_kg,sex\n{trc},,1.68,62.6,female\n")  # no name
    posture.process.process_manifest_trial(read_manifest(tmp_path / "m.csv")[0], tmp_path / "c")
    assert names == ["walk_07", "S4", "subject"]
