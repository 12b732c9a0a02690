"""kb build: results folders into SQLite; rebuild adds, duplicates are stored once, only good trials of one
task go in (saying what was left out and why), a crash keeps the old file and leaves nothing behind,
an empty build is refused."""
from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import kb
from kb import interpolate, schema
from kb.builder import SkipCode
from skeletons.errors import KnowledgeBaseError
from _cohort import cohort_bodies, set_summary, truth, write_cohort, write_trial

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def cohort(tmp_path_factory):
    root = tmp_path_factory.mktemp("kb_build")
    bodies = cohort_bodies(16, seed=3)
    write_cohort(root / "a", bodies.iloc[:12], trials=2)
    write_cohort(root / "b", bodies.iloc[12:], trials=1, seed=5)
    return root


def count(path: Path, table: str) -> int:
    con = sqlite3.connect(path)
    try:
        return con.execute(f"SELECT COUNT(*) FROM {table}").fetchone()[0]
    finally:
        con.close()


def test_build_stores_every_trial_and_the_method_choice(cohort, tmp_path):
    out = tmp_path / "kb.sqlite"
    report = kb.build([cohort / "a"], out)
    assert (len(report.added), len(report.duplicates), len(report.skipped)) == (24, 0, 0)
    assert (count(out, "trials"), count(out, "subjects")) == (24, 12)
    assert count(out, "trial_values") == 24 * 27  # 20 angles, torque, contact, 2 comfort, 3 vibration
    base = kb.open(out)
    assert base.metadata["schema_version"] == schema.SCHEMA_VERSION == 2
    assert len(base.quantities) == 27
    models = base.models()
    assert set(models["method"]) <= {"linear", "rbf", "gp"}
    # every candidate scored, by leave-one-subject-out RMSE, for every quantity
    assert {"loso_rmse[linear/factor]", "loso_rmse[rbf/factor]", "loso_rmse[gp/factor]",
            "loso_rmse[gp/per_sex]"} <= set(models.columns)
    choice = base.metadata["method_choice"]
    assert sum(v["chosen"] for v in choice.values()) == 27
    # the one-standard-error rule: the chosen model is never more complex than the lowest-error one
    best = models.filter(like="loso_rmse[").idxmin(axis=1).str.slice(10, -1)
    chosen = models["method"] + "/" + models["sex_mode"]
    assert all(interpolate._complexity(c) <= interpolate._complexity(b) for c, b in zip(chosen, best))


def test_rebuild_adds_new_trials_and_stores_a_trial_once(cohort, tmp_path):
    out = tmp_path / "kb.sqlite"
    kb.build([cohort / "a"], out)
    again = kb.build([cohort / "a"], out)
    assert (len(again.added), len(again.duplicates)) == (0, 24)
    assert count(out, "trials") == 24
    more = kb.build([cohort], out)  # a and b: only b is new
    assert (len(more.added), len(more.duplicates)) == (4, 24)
    assert (count(out, "trials"), count(out, "subjects")) == (28, 16)
    assert len(kb.open(out).subjects) == 16
    assert not any("already stored" in n for n in more.notes)  # the same folders again: nothing to say


def test_a_variant_of_a_stored_recording_is_named_in_the_report(cohort, tmp_path):
    """A batch variant (the same capture processed with other settings, in its own folder) is not added:
    the report says so instead of counting it silently as 'already stored' (a walkthrough)."""
    import shutil

    first = sorted(p for p in (cohort / "a").iterdir() if (p / "summary.json").is_file())[0]
    variant = tmp_path / "variants" / f"{first.name}_nostatic"
    shutil.copytree(first, variant)
    out = tmp_path / "kb.sqlite"
    kb.build([cohort / "a"], out)
    report = kb.build([variant.parent], out)
    assert (len(report.added), len(report.duplicates)) == (0, 1)
    (note,) = [n for n in report.notes if "already stored" in n]
    assert note.startswith(f"{variant}: the same capture and subject as ") and str(first.resolve()) in note
    assert "a knowledge base counts each recording once" in note


def test_unfinished_and_broken_trials_are_skipped_and_named(tmp_path):
    bodies = cohort_bodies(8, seed=4)
    write_cohort(tmp_path / "res", bodies, trials=1)
    (tmp_path / "res" / "S000_T0" / "summary.json").unlink()  # killed before summary.json was written
    (tmp_path / "res" / "S001_T0" / "summary.json").write_text("{not json")
    report = kb.build([tmp_path / "res"], tmp_path / "kb.sqlite")
    assert len(report.added) == 6
    reasons = {s.folder.name: s.why for s in report.skipped}
    assert "no summary.json" in reasons["S000_T0"] and "Rerun 'posture process'" in reasons["S000_T0"]
    assert "not valid JSON" in reasons["S001_T0"]
    assert "2 skipped" in report.lines()[0]


def test_angles_come_from_angles_csv_when_the_summary_lacks_them(tmp_path):
    bodies = cohort_bodies(7, seed=6)
    write_cohort(tmp_path / "res", bodies, trials=1)
    folder = tmp_path / "res" / "S002_T0"
    summary = json.loads((folder / "summary.json").read_text())
    knee = summary["angles_seated_median_deg"].pop("knee_l")
    (folder / "summary.json").write_text(json.dumps(summary))
    out = tmp_path / "kb.sqlite"
    kb.build([tmp_path / "res"], out)
    con = sqlite3.connect(out)
    got = con.execute("SELECT v.value FROM trial_values v JOIN trials t USING (trial_id) "
                      "WHERE t.results_dir LIKE '%S002_T0' AND v.quantity = 'knee_l_deg'").fetchone()[0]
    con.close()
    assert got == pytest.approx(knee, abs=1e-9)


def test_bad_inputs_name_the_file_and_the_fix(tmp_path):
    with pytest.raises(KnowledgeBaseError, match="nowhere: results folder not found"):
        kb.build([tmp_path / "nowhere"], tmp_path / "kb.sqlite")
    (tmp_path / "res").mkdir()
    notkb = tmp_path / "notes.sqlite"
    notkb.write_text("hello, this is not a database at all" * 40)
    with pytest.raises(KnowledgeBaseError, match="notes.sqlite: exists and is not a knowledge base.*Build into a new file"):
        kb.build([tmp_path / "res"], notkb)
    assert notkb.read_text().startswith("hello")  # left as it was
    with pytest.raises(KnowledgeBaseError, match="missing.sqlite: knowledge base not found.*posture kb build"):
        kb.open(tmp_path / "missing.sqlite")


def test_impossible_subject_in_a_summary_is_skipped(tmp_path):
    bodies = cohort_bodies(7, seed=7)
    write_cohort(tmp_path / "res", bodies, trials=1)
    t = {k: float(v) for k, v in truth(1.7, 70.0, "male").items()}
    write_trial(tmp_path / "res" / "giant", "giant", "male", 17.0, 70.0, t)
    report = kb.build([tmp_path / "res"], tmp_path / "kb.sqlite")
    why = {s.folder.name: s.why for s in report.skipped}["giant"]
    assert "stature_m=17.0 is outside" in why


def test_a_trial_without_seated_frames_is_left_out(tmp_path):
    bodies = cohort_bodies(7, seed=7)
    write_cohort(tmp_path / "res", bodies, trials=1)
    t = {k: float(v) for k, v in truth(1.7, 70.0, "male").items()}
    walk = write_trial(tmp_path / "res" / "walking", "walker", "male", 1.7, 70.0, t)
    summary = json.loads((walk / "summary.json").read_text())
    summary["seated_frames"] = 0
    (walk / "summary.json").write_text(json.dumps(summary))
    report = kb.build([tmp_path / "res"], tmp_path / "kb.sqlite")
    [skip] = [s for s in report.skipped if s.folder.name == "walking"]
    assert "no seated frame" in skip.why and skip.code is SkipCode.NO_SEATED_FRAME
    assert len(kb.open(tmp_path / "kb.sqlite").subjects) == 7


def test_build_keeps_one_task(tmp_path):
    bodies = cohort_bodies(8, seed=11)
    write_cohort(tmp_path / "res", bodies, trials=1)
    t = {k: float(v) for k, v in truth(1.7, 70.0, "male").items()}
    sts = write_trial(tmp_path / "res" / "sts", "riser", "male", 1.7, 70.0, t)
    summaries = sorted((tmp_path / "res").rglob("summary.json"))
    for path in summaries:  # the cohort drives; one subject stood up from a chair
        d = json.loads(path.read_text())
        d["task"] = "sit-to-stand" if path.parent == sts else "driving (sedan)"
        path.write_text(json.dumps(d))
    report = kb.build([tmp_path / "res"], tmp_path / "kb.sqlite", task="Driving")
    assert len(report.added) == 8 and report.task == "driving (sedan)"
    assert report.other_tasks == {"sit-to-stand": 1}
    assert "left out 1 trial(s) of other tasks: 'sit-to-stand' (1 trial)" in "\n".join(report.lines())
    base = kb.open(tmp_path / "kb.sqlite")
    assert "riser" not in set(base.subjects["name"]) and base.metadata["task"] == "driving (sedan)"
    # without --task the two tasks are not mixed: refused, naming them and the two ways out
    with pytest.raises(KnowledgeBaseError, match=r"other.sqlite: the trials have 2 tasks, 'driving \(sedan\)' \(8 trials\), "
                                                 r"'sit-to-stand' \(1 trial\); .*Pass --task 'driving \(sedan\)'.*--per-task"):
        kb.build([tmp_path / "res"], tmp_path / "other.sqlite")
    assert not (tmp_path / "other.sqlite").exists()
    # the knowledge base keeps its task
    with pytest.raises(KnowledgeBaseError, match="holds task 'driving \\(sedan\\)'; the trials of --task 'sit' are 'sit-to-stand'"):
        kb.build([tmp_path / "res"], tmp_path / "kb.sqlite", task="sit")


@pytest.mark.slow
def test_a_build_killed_half_way_leaves_the_old_database_answering_and_nothing_else(tmp_path):
    small = cohort_bodies(8, seed=8)
    write_cohort(tmp_path / "old", small, trials=1)
    out = tmp_path / "kb.sqlite"
    kb.build([tmp_path / "old"], out)
    before = kb.open(out).query(stature_m=1.70, mass_kg=68.0, sex="male").mean.copy()
    new = cohort_bodies(12, seed=9)
    new["name"] = [f"N{i:03d}" for i in range(len(new))]
    write_cohort(tmp_path / "new", new, trials=1)
    # the child announces when every new trial is inserted and the models are being fitted, then is killed there
    code = (
        "import sys, time; import kb.builder; b = sys.modules['kb.builder']\n"
        "def fit_models(con):\n"
        "    print('fitting', flush=True); time.sleep(60)\n"
        "b.fit_models = fit_models\n"
        f"b.build([{str(tmp_path / 'new')!r}], {str(out)!r})\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "fitting"
        assert sorted(p.name for p in tmp_path.iterdir() if p.is_file()) == ["kb.sqlite"]  # the work is in memory
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL
    assert sorted(p.name for p in tmp_path.iterdir() if p.is_file()) == ["kb.sqlite"]  # no temporary file, no journal
    assert count(out, "trials") == 8
    after = kb.open(out).query(stature_m=1.70, mass_kg=68.0, sex="male").mean
    np.testing.assert_array_equal(after, before)


def test_the_leftover_of_a_build_killed_while_writing_is_removed_by_the_next(tmp_path):
    write_cohort(tmp_path / "res", cohort_bodies(8, seed=12), trials=1)
    out = tmp_path / "kb.sqlite"
    kb.build([tmp_path / "res"], out)
    leftovers = [tmp_path / ".kb.x1y2z3.tmp.sqlite", tmp_path / ".kb.x1y2z3.tmp.sqlite-journal"]
    for f in leftovers:  # what a build killed during its final copy (or an older posture) leaves
        f.write_bytes(b"half a database")
        os.utime(f, (time.time() - 3600, time.time() - 3600))
    fresh = tmp_path / ".kb.a9b8c7.tmp.sqlite"  # a build writing right now: left alone
    fresh.write_bytes(b"being written")
    report = kb.build([tmp_path / "res"], out)
    assert not any(f.exists() for f in leftovers) and fresh.exists()
    assert any("removed .kb.x1y2z3.tmp.sqlite, left by an interrupted build" in n for n in report.notes)


def test_poor_and_failed_trials_are_left_out_by_default_and_the_build_says_why(tmp_path):
    bodies = cohort_bodies(9, seed=13)
    write_cohort(tmp_path / "res", bodies, trials=1, status={"S007": "poor", "S008": "failed"})
    set_summary(tmp_path / "res" / "S000_T0", status="ok", status_reasons=[])  # the gate's "ok", and older results without it
    out = tmp_path / "kb.sqlite"
    report = kb.build([tmp_path / "res"], out)
    assert len(report.added) == 7
    why = {lo.folder.name: lo.why for lo in report.left_out}
    assert {lo.folder.name: lo.status for lo in report.left_out} == {"S007_T0": "poor", "S008_T0": "failed"}
    assert why["S007_T0"] == "status poor (marker RMS 2.5 cm (test: poor)); pass --include-poor to keep poor trials"
    assert why["S008_T0"].startswith("status failed (marker RMS 2.5 cm (test: failed)); a failed trial never enters")
    text = "\n".join(report.lines())
    assert "2 left out" in text and "left out" in text and "S007_T0: status poor" in text
    kept = kb.build([tmp_path / "res"], tmp_path / "with_poor.sqlite", include_poor=True)
    assert len(kept.added) == 8 and [lo.folder.name for lo in kept.left_out] == ["S008_T0"]
    con = sqlite3.connect(tmp_path / "with_poor.sqlite")
    statuses = dict(con.execute("SELECT s.name, status FROM trials t JOIN subjects s USING (subject_id) "
                                "WHERE s.name IN ('S000', 'S007')").fetchall())
    con.close()
    assert sorted(statuses.values()) == ["ok", "poor"]
    # a status the gate does not write is a skipped trial, not an ok one
    set_summary(tmp_path / "res" / "S001_T0", status="great")
    report = kb.build([tmp_path / "res"], tmp_path / "third.sqlite")
    assert "status='great' is not one of ok, poor, failed" in {s.folder.name: s.why for s in report.skipped}["S001_T0"]


def test_one_knowledge_base_per_task_on_request(tmp_path, capsys):
    from posture.cli import main

    write_cohort(tmp_path / "res", cohort_bodies(8, seed=14), trials=1)
    write_cohort(tmp_path / "res2", cohort_bodies(7, seed=15).assign(name=lambda t: "R" + t["name"]), trials=1)
    for path in (tmp_path / "res").rglob("summary.json"):
        set_summary(path.parent, task="driving (sedan)")
    for path in (tmp_path / "res2").rglob("summary.json"):
        set_summary(path.parent, task="driving (suv)")
    with pytest.raises(KnowledgeBaseError, match=r"--task 'driving' matches 2 tasks, .*Give one of them in full"):
        kb.build([tmp_path], tmp_path / "kb.sqlite", task="driving")
    assert main(["kb", "build", str(tmp_path / "res"), str(tmp_path / "res2"), "--out", str(tmp_path / "kb.sqlite"),
                 "--per-task"]) == 0
    out = capsys.readouterr().out
    assert "2 knowledge base(s), one per task: " in out
    assert f"{tmp_path / 'kb.driving-sedan.sqlite'} (driving (sedan))" in out
    assert len(kb.open(tmp_path / "kb.driving-suv.sqlite").subjects) == 7
    assert kb.open(tmp_path / "kb.driving-sedan.sqlite").metadata["task"] == "driving (sedan)"
    assert not (tmp_path / "kb.sqlite").exists()


def test_an_empty_build_is_refused_and_writes_nothing(tmp_path, capsys):
    from posture.cli import main

    (tmp_path / "empty").mkdir()
    with pytest.raises(KnowledgeBaseError, match=r"kb.sqlite: no trial to store \(0 results folder\(s\) found.*"
                                                 "an empty knowledge base is not written"):
        kb.build([tmp_path / "empty"], tmp_path / "kb.sqlite")
    assert main(["kb", "build", str(tmp_path / "empty"), "--out", str(tmp_path / "kb.sqlite")]) == 2
    assert capsys.readouterr().err.count("\n") == 1
    write_cohort(tmp_path / "few", cohort_bodies(4, seed=16), trials=2)
    with pytest.raises(KnowledgeBaseError, match="4 subject\\(s\\) hold too few values to fit any model \\(at least 6"):
        kb.build([tmp_path / "few"], tmp_path / "kb.sqlite")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty", "few"]
    # poor trials left out are counted in the refusal (a walkthrough: its one line did not say so)
    bodies = cohort_bodies(7, seed=16)
    write_cohort(tmp_path / "some_poor", bodies, trials=1, status={n: "poor" for n in bodies["name"][:2]})
    with pytest.raises(KnowledgeBaseError, match=r"5 subject\(s\) hold too few values .* Add trials of more subjects "
                                                 r"\(2 trial\(s\) were left out, 2 of them poor: --include-poor keeps those\)\.$") as err:
        kb.build([tmp_path / "some_poor"], tmp_path / "kb.sqlite")
    # ... and named, so that a user knows which folders to look at (a walkthrough had to search for them)
    assert "nothing is written. Left out: " in str(err.value)
    poor_folders = sorted(p.parent.name for p in (tmp_path / "some_poor").rglob("summary.json")
                          if json.loads(p.read_text()).get("status") == "poor")
    assert len(poor_folders) == 2 and all(f"{name} (poor)" in str(err.value) for name in poor_folders), str(err.value)


def test_overwriting_a_file_that_is_not_a_knowledge_base_suggests_a_command_that_works(tmp_path, capsys):
    from posture.cli import main

    write_cohort(tmp_path / "res", cohort_bodies(7, seed=17), trials=1)
    notes = tmp_path / "notes.sqlite"
    notes.write_text("my notes, not a database\n" * 50)
    code = main(["kb", "build", str(tmp_path / "res"), "--out", str(notes)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and notes.read_text().startswith("my notes")
    assert "notes.sqlite: exists and is not a knowledge base this posture can add to" in err
    suggested = err.split("'posture ")[1].split("'")[0].split()  # kb build RESULTS --out <new file>
    assert suggested[:2] == ["kb", "build"] and suggested[-2] == "--out"
    assert main([*suggested[:2], str(tmp_path / "res"), *suggested[3:]]) == 0  # the suggestion works
    assert len(kb.open(suggested[-1]).subjects) == 7
    with pytest.raises(KnowledgeBaseError, match="res: is a folder; --out names the knowledge-base file"):
        kb.build([tmp_path / "res"], tmp_path / "res")


@pytest.mark.parametrize("sexes", [("female",), ("female", "male")])
def test_subjects_whose_mass_rises_in_step_with_stature_build(tmp_path, sexes):
    """A walkthrough's six women of 1.62-1.77 m and 58-73 kg (mass = 58 + 100 (stature - 1.62)): 'internal error:
    LinAlgError: Singular matrix' from the Gaussian process's likelihood, whose trend had collinear columns."""
    stature = np.linspace(1.62, 1.77, 8)
    bodies = pd.DataFrame({"name": [f"P{i}" for i in range(8)], "sex": [sexes[i % len(sexes)] for i in range(8)],
                           "stature_m": stature.round(3), "mass_kg": (58.0 + 100.0 * (stature - 1.62)).round(1)})
    write_cohort(tmp_path / "res", bodies, trials=1)
    report = kb.build([tmp_path / "res"], tmp_path / "kb.sqlite")
    assert report.n_subjects == 8 and report.n_models == 27  # as many as 8 bodies of unrelated masses give
    pred = kb.open(tmp_path / "kb.sqlite").query(stature_m=1.70, mass_kg=66.0, sex=sexes[0])
    assert np.isfinite(pred.mean).all()


def test_a_quantity_too_few_subjects_have_is_named_as_not_modelled(tmp_path, capsys):
    """A walkthrough: one trial's missing knee_l and another's 'abc' took the knee out of the models, and
    kb build only said 'N quantities modelled'."""
    from posture.cli import main

    write_cohort(tmp_path / "res", cohort_bodies(8, seed=18), trials=1)
    summaries = sorted((tmp_path / "res").rglob("summary.json"))
    for i, path in enumerate(summaries[:3]):
        s = json.loads(path.read_text())
        s["angles_seated_median_deg"]["knee_l"] = None if i else "abc"
        path.write_text(json.dumps(s))
    assert main(["kb", "build", str(tmp_path / "res"), "--out", str(tmp_path / "kb.sqlite")]) == 0
    out = capsys.readouterr().out
    assert ("note: not modelled, too few subjects with a value (at least 6 needed; a cell that is not a number "
            "counts as none): knee_l_deg (5 of 8)") in out, out
    assert "knee_l_deg" not in kb.open(tmp_path / "kb.sqlite").quantities
