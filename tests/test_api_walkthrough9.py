"""A Python-only first day (walkthrough 9): what a script gets from the library matches what ``posture
process`` gives and refuses. Each test names the walkthrough's finding it pins.

- #2 ``process_trial`` / ``write_results`` refuse a folder holding another capture's results;
- #3 the documented recipe ``analyse_trial(capture, skeleton_for(subject, static=...))`` runs the static trial's check;
- #4 ``analyse_trial`` runs with one BLAS thread, whatever the caller's limit;
- #6 the analysis warnings are Python warnings, once each, the reader's notes not among them;
- #7 frames the fit could not solve have NaN angles and torques;
- #8 wrong argument types are one-line TypeErrors saying what to pass;
- #9 ``read_results`` of a missing folder or a batch's folder says so;
- #12 ``posture.__version__``; an unnamed subject is named after the capture, as the CLI names it.
"""
from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import warnings

import numpy as np
import pandas as pd
import pytest

import posture
from _paths import MOCAP, STS1
from posture.angle_names import ANGLE_COLUMNS
from posture.atomic import write_json
from posture.hashing import file_sha256
from posture.io import read_capture, write_trc
from posture.process import AnalysisWarning, analyse_trial, process_trial
from posture.results import TrialResult, read_results, subject_block, write_results
from posture.scale import skeleton_for, static_trial
from skeletons import Subject
from skeletons.errors import PostureError

SUBJECT4 = Subject(1.68, 62.6, "female", name="Subject4")
GRF = STS1.parent.parent / "ID/STS1_grf.mot"
#: a static trial of another person (OpenSim's gait2354 subject01): posture.static_match tells it apart
OTHER_STATIC = MOCAP / "opensim-models/Pipelines/Gait2354_Simbody/subject01_static.trc"


def _quiet_read(path, **options):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_capture(path, **options)


def _processed(folder, capture, *, trial="walk1", sha="0" * 64):
    """A finished results folder of ``capture`` (its summary and one table), as ``posture process`` leaves it."""
    folder.mkdir(parents=True)
    write_json(folder / "summary.json", {"schema": 2, "trial": trial, "status": "ok",
                                         "capture": {"file": str(capture), "sha256": sha}})
    (folder / "residuals.csv").write_text("time_s,rms_m\n0,0.01\n")
    return {p.name: p.read_bytes() for p in folder.iterdir()}


def _result_of(capture, sha, trial="t1", status="ok") -> TrialResult:
    return TrialResult(summary={"schema": 2, "trial": trial, "status": status,
                                "capture": {"file": str(capture), "sha256": sha}},
                       angles=pd.DataFrame({"time_s": [0.0], "knee_l_deg": [95.0]}))


# -- #2 another capture's results are not replaced -------------------------------------------------------

def test_process_trial_refuses_to_replace_another_captures_results(tmp_path, monkeypatch):
    """A walkthrough: a loop over subjects who each had an STS1.trc wrote each over the last, without a word."""
    kept = _processed(tmp_path / "STS1", tmp_path / "other/STS1.trc", trial="STS1")
    import posture.process

    def analysed(capture, skeleton, **options):  # the analysis is not what is tested: an ok result of STS1
        return _result_of(STS1.resolve(), file_sha256(STS1), "STS1")

    monkeypatch.setattr(posture.process, "_analyse_trial", analysed)
    with pytest.raises(PostureError) as caught:
        process_trial(STS1, SUBJECT4, out_dir=tmp_path / "STS1")
    assert str(caught.value) == (f"out_dir {tmp_path / 'STS1'}: holds the results of another trial STS1, capture "
                                 f"{tmp_path / 'other/STS1.trc'}, which this one would replace. Give another out_dir, "
                                 "or remove that folder first.")
    assert {p.name: p.read_bytes() for p in (tmp_path / "STS1").iterdir()} == kept


def test_write_results_refuses_another_capture_and_rewrites_the_same_one(tmp_path):
    a, b = tmp_path / "a.trc", tmp_path / "b.trc"
    a.write_text("one recording\n")
    b.write_text("another recording\n")
    written = write_results(_result_of(a, file_sha256(a)), tmp_path / "out")
    with pytest.raises(PostureError, match=r"out_dir .*out: holds the results of another trial t1, capture .*a\.trc, "
                                           r"which this one would replace\. Give another out_dir, or remove that folder"):
        write_results(_result_of(b, file_sha256(b)), tmp_path / "out")
    assert json.loads((tmp_path / "out/summary.json").read_text())["files_sha256"] == written["files_sha256"]
    # the same bytes under another name (a capture moved or copied) are the same recording: a rerun
    write_results(_result_of(tmp_path / "moved/a.trc", file_sha256(a)), tmp_path / "out")
    # a failed result lands beside a finished one (posture.results.written_to): it replaces nothing, and is written
    beside = write_results(_result_of(b, file_sha256(b), status="failed"), tmp_path / "out")
    assert beside["capture"]["file"] == str(b) and (tmp_path / "out.failed/summary.json").is_file()
    # a prediction (no capture) over a processed trial, and one trial into a batch's folder: refused as by the CLI
    with pytest.raises(PostureError, match="holds the results of another trial t1"):
        write_results(TrialResult(summary={"trial": "predicted_sedan", "capture": {"file": None}}), tmp_path / "out")
    (tmp_path / "batch").mkdir()
    (tmp_path / "batch/batch_summary.csv").write_text("trial,status\n")
    with pytest.raises(PostureError, match=r"out_dir .*batch: is a batch's folder"):
        write_results(_result_of(a, file_sha256(a)), tmp_path / "batch")


# -- #8 wrong argument types ---------------------------------------------------------------------------

def test_wrong_argument_types_are_one_line_type_errors_that_say_what_to_pass():
    skeleton = skeleton_for(SUBJECT4)
    with pytest.raises(TypeError, match=r"analyse_trial takes a Capture, not the path '.*STS1\.trc': read it with "
                                        r"posture\.read_capture\(path\), or process the file with posture\.process_trial"):
        analyse_trial(str(STS1), skeleton)
    capture = _quiet_read(STS1).frames(0, 5)
    with pytest.raises(TypeError, match=r"analyse_trial takes the subject's Skeleton, not a Subject: pass "
                                        r"posture\.skeleton_for\(subject\)"):
        analyse_trial(capture, SUBJECT4)
    with pytest.raises(TypeError, match=r"analyse_trial's static takes a Capture, not a PosixPath: pass "
                                        r"static=posture\.read_capture\(static_path\)\."):
        analyse_trial(capture, skeleton, static=OTHER_STATIC)
    with pytest.raises(TypeError, match=r"skeleton_for takes a Subject \(stature_m, mass_kg, sex\), not a tuple: pass "
                                        r"posture\.Subject\(1\.68, 62\.6, 'female'\)\."):
        skeleton_for((1.68, 62.6, "female"))
    with pytest.raises(TypeError, match=r"process_trial takes a Subject .*not a dict"):
        process_trial(STS1, {"stature_m": 1.68}, out_dir="unused")
    with pytest.raises(TypeError, match=r"process_trial takes the capture's path; for a Capture already read, use "
                                        r"posture\.analyse_trial"):
        process_trial(capture, SUBJECT4, out_dir="unused")


# -- #9 read_results of what is no trial's folder ----------------------------------------------------------

def test_read_results_says_a_folder_is_missing_a_file_or_a_batchs(tmp_path, make_trial):
    with pytest.raises(PostureError, match=r"does_not_exist: no such results folder\. Check the path"):
        read_results(tmp_path / "does_not_exist")
    make_trial(tmp_path / "batch" / "T1", n_frames=5)
    make_trial(tmp_path / "batch" / "T2", n_frames=5)
    with pytest.raises(PostureError) as caught:
        read_results(tmp_path / "batch")
    assert str(caught.value) == (f"{tmp_path / 'batch'}: is a batch's folder (trial folders T1, T2), not one trial's. "
                                 "Read each trial's: [read_results(f) for f in "
                                 f"posture.results.find_results({str(tmp_path / 'batch')!r})].")
    with pytest.raises(PostureError, match=r"summary\.json: is a file, not a results folder; give its folder"):
        read_results(tmp_path / "batch" / "T1" / "summary.json")
    # a folder that exists is read whatever it lacks: an empty one, a damaged trial
    (tmp_path / "empty").mkdir()
    assert not read_results(tmp_path / "empty").finished
    (tmp_path / "batch" / "T1" / "q.npy").write_bytes(b"\x93NUMPY")
    back = read_results(tmp_path / "batch" / "T1")
    assert back.finished and "q.npy" in back.unreadable


# -- #12 version ------------------------------------------------------------------------------------------

def test_the_version_is_the_installed_metadata_and_import_stays_light():
    from importlib.metadata import version

    assert posture.__version__ == version("posture")
    code = "import posture, sys; print('importlib.metadata' in sys.modules, 'posture.process' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "False"]


# -- #4 one BLAS thread -------------------------------------------------------------------------------------

#: run in a process of its own whose BLAS pool has 2 threads whatever the test runner's environment says
#: (a runner with OPENBLAS_NUM_THREADS=1 would leave nothing to limit)
_BLAS_SCRIPT = """
import warnings
from threadpoolctl import threadpool_info, threadpool_limits
import posture.contacts
from posture.io import read_capture
from posture.process import analyse_trial
from posture.scale import skeleton_for
from skeletons import Subject

def blas_threads():
    return max((p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"), default=0)

seen = []
polish = posture.contacts._polish
def watched(*args, **kwargs):
    seen.append(blas_threads())
    return polish(*args, **kwargs)
posture.contacts._polish = watched
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    capture = read_capture({sts1!r}).frames(0, 20)
    with threadpool_limits(limits=2, user_api="blas"):
        outer = blas_threads()
        analyse_trial(capture, skeleton_for(Subject(1.68, 62.6, "female", name="Subject4")), seated="all")
        after = blas_threads()
print(outer, after, sorted(set(seen)), len(seen))
"""


def test_analyse_trial_solves_with_one_blas_thread_and_gives_the_callers_limit_back():
    import os

    env = {**os.environ, "OPENBLAS_NUM_THREADS": "2", "OMP_NUM_THREADS": "2", "MKL_NUM_THREADS": "2"}
    out = subprocess.run([sys.executable, "-c", _BLAS_SCRIPT.format(sts1=str(STS1))], capture_output=True, text=True,
                         check=True, env=env).stdout.split(maxsplit=3)
    outer, after, seen, calls = int(out[0]), int(out[1]), out[2], int(out[3].split()[-1])
    assert outer == 2 and after == 2  # the caller's limit, back
    assert seen == "[1]" and calls > 0  # every contact solve ran on one BLAS thread


# -- #6, #7 unfitted frames and the warnings a script sees ---------------------------------------------

@pytest.fixture(scope="module")
def gapped():
    """STS1 frames 0-149 with every marker missing on frames 60-89 (not fitted), the plain skeleton."""
    capture = _quiet_read(STS1).frames(0, 150)
    positions = capture.positions_m.copy()
    positions[60:90] = np.nan
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = analyse_trial(dataclasses.replace(capture, positions_m=positions), skeleton_for(SUBJECT4))
    return result, caught


@pytest.mark.slow
def test_unfitted_frames_have_nan_angles_and_torques_and_are_left_out_of_the_medians(gapped):
    result, _ = gapped
    unfitted = np.zeros(150, bool)
    unfitted[60:90] = True
    angles, torques = result.angles, result.torques
    assert angles.loc[unfitted, ANGLE_COLUMNS].isna().all().all()
    assert np.isfinite(angles.loc[~unfitted, "knee_l_deg"]).all()
    joints = [c for c in torques.columns if c != "time_s"]
    assert torques.loc[unfitted, joints].isna().all().all() and np.isfinite(torques.loc[~unfitted, "torque_knee_angle_l_nm"]).all()
    assert result.residuals.loc[unfitted, "rms_m"].isna().all()
    seated = angles["seated"].to_numpy() == 1
    assert seated[unfitted].any()  # the seated frames were found on every frame's posture, as before
    assert result.summary["angles_seated_median_deg"]["knee_l"] == pytest.approx(
        float(np.median(angles.loc[seated & ~unfitted, "knee_l_deg"])))
    assert any(w.startswith("30 of 150 frames have fewer than 3 markers: not fitted; their angles and torques are NaN")
               for w in result.summary["warnings"])


@pytest.mark.slow
def test_the_analysis_warnings_are_python_warnings_once_each_without_the_readers_notes(gapped):
    result, caught = gapped
    raised = [str(w.message) for w in caught if w.category is AnalysisWarning]
    lines = result.summary["warnings"]
    notes = [w for w in lines if w.startswith("capture: ")]
    assert notes  # STS1 is y up: the reader's notes are in the summary ...
    assert raised == [f"STS1: {w}" for w in lines if w not in notes]  # ... and not raised; each warning once
    assert {w.filename for w in caught if w.category is AnalysisWarning} == {__file__}  # where the script called
    assert any("held near the neutral posture" in w for w in raised)
    assert any("30 of 150 frames have fewer than 3 markers" in w for w in raised)


# -- #3 the documented recipe checks the static trial -------------------------------------------------------

@pytest.mark.slow
def test_the_documented_recipe_fails_a_static_trial_of_another_person():
    """README's 'From Python': skeleton_for(subject, static=...) then analyse_trial(capture, skeleton, grf=...),
    without static=. A static trial of another person gave 'poor' and no static in the summary; the CLI 'failed'."""
    capture = _quiet_read(STS1).frames(0, 150)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        skeleton = skeleton_for(SUBJECT4, static=OTHER_STATIC)
        result = analyse_trial(capture, skeleton, grf=GRF)
    s = result.summary
    assert s["status"] == "failed" and s["status_reasons"][0].startswith("the static trial is probably not this subject's")
    assert s["static"] == {"file": str(OTHER_STATIC.resolve()), "sha256": file_sha256(OTHER_STATIC)}
    assert s["quality"]["static_distance_change"] > 0.10 and s["girdle"] is False
    assert static_trial(skeleton).source == OTHER_STATIC and static_trial(skeleton_for(SUBJECT4)) is None



@pytest.mark.slow
def test_a_scaled_skeleton_whose_static_trial_is_unknown_is_warned_about(tmp_path):
    from posture.scale import load_personalisation, personalise, save_personalisation

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scaled = personalise(skeleton_for(SUBJECT4), _quiet_read(OTHER_STATIC))  # not through skeleton_for: unknown
    loaded = load_personalisation(save_personalisation(tmp_path / "p.json", scaled))
    capture = _quiet_read(STS1).frames(0, 30)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", AnalysisWarning)
        result = analyse_trial(capture, loaded, seated="all")
    said = [str(w.message) for w in caught if w.category is AnalysisWarning]
    assert ("STS1: the skeleton was scaled on a static trial that was not given (static=): the check that the static "
            "trial is this subject's (posture.static_match) was skipped. Pass static=posture.read_capture(static_path), "
            "or build the skeleton with posture.skeleton_for(subject, static=static_path).") in said
    assert result.summary["static"] is None and result.summary["quality"]["static_distance_change"] is None
    with warnings.catch_warnings(record=True) as caught:  # given, it is checked, and nothing is said
        warnings.simplefilter("always", AnalysisWarning)
        given = analyse_trial(capture, loaded, seated="all", static=_quiet_read(OTHER_STATIC))
    assert given.summary["status"] == "failed" and not any("was not given" in str(w.message) for w in caught)


# -- #12 an unnamed subject, #6 process_trial warns too ------------------------------------------------------

@pytest.mark.slow
def test_process_trial_names_an_unnamed_subject_after_the_capture_and_warns(tmp_path):
    trc = write_trc(tmp_path / "walk_07.trc", _quiet_read(STS1).frames(0, 40))
    with pytest.warns(AnalysisWarning, match=r"walk_07: held near the neutral posture"):
        s = process_trial(trc, Subject(1.68, 62.6, "female"), out_dir=tmp_path / "a", seated="all")
    assert s["subject"]["name"] == "walk_07"  # as 'posture process' names it (--name defaults to the stem)
    assert read_results(tmp_path / "a").subject.name == "walk_07"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AnalysisWarning)
        named = process_trial(trc, SUBJECT4, out_dir=tmp_path / "b", seated="all")
    assert named["subject"] == subject_block(SUBJECT4)
