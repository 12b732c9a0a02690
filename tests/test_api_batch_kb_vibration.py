"""The Python API as a first-time user calls it (walkthrough 9, items 8, 10 and 11): a path where a list or an opened
object is expected, a DataFrame manifest, Parquet from ``run_batch``, the renaming of a row that cannot run, and
labelled vibration results."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import kb
from kb.builder import find_trial_folders
from posture.batch import read_manifest, run_batch
from posture.cli import main
from posture.parquet import COLUMNS, write_batch_parquet
from posture.results import TrialResult, write_results
from posture.vibration import FiveDOF, LumpedModel, Link, iso2631
from skeletons.errors import BatchError, CaptureError
from skeletons.types import Subject
from _cohort import cohort_bodies, truth, write_cohort


# --- kb: a path for a list, a path for an opened knowledge base ---------------------------------------------------
@pytest.fixture(scope="module")
def small_kb(tmp_path_factory):
    """Results of 8 subjects (2 trials each) under ``root/res`` and their knowledge base ``root/kb.sqlite``."""
    root = tmp_path_factory.mktemp("api_kb")
    bodies = cohort_bodies(8, seed=7)
    write_cohort(root / "res", bodies, trials=2, seed=8)
    kb.build([root / "res"], root / "kb.sqlite")
    return root, bodies


def test_kb_build_takes_one_results_folder_as_a_str_or_a_path(small_kb, tmp_path, monkeypatch):
    """A walkthrough: kb.build("results", out) iterated the str's characters, searched '/' for results (6 s) and
    failed with 't: results folder not found'."""
    root, _ = small_kb
    monkeypatch.chdir(root)  # a relative str: the old code looked for the folders 'r', 'e', 's'
    assert find_trial_folders("res") == find_trial_folders([Path("res")])
    assert len(find_trial_folders("res")) == 16
    report = kb.build("res", tmp_path / "from_str.sqlite")
    assert (len(report.added), report.n_trials, report.n_subjects) == (16, 16, 8)
    again = kb.build(root / "res", tmp_path / "from_str.sqlite")  # a Path: the same trials, already stored
    assert (len(again.added), len(again.duplicates)) == (0, 16)
    [per_task] = kb.build_per_task(str(root / "res"), tmp_path / "per_task.sqlite")
    assert per_task.n_trials == 16
    with pytest.raises(TypeError, match=r"^results: expected a results folder \(str or Path\) or a list of them, "
                                        r"got int\.$"):
        kb.build(42, tmp_path / "x.sqlite")


def test_kb_validate_and_accommodation_take_the_path_of_the_knowledge_base(small_kb, tmp_path):
    """A walkthrough: kb.validate("kb.sqlite") raised AttributeError: 'str' object has no attribute 'subjects'."""
    root, bodies = small_kb
    path = root / "kb.sqlite"
    opened = kb.open(path)
    by_path = kb.validate(str(path))
    pd.testing.assert_frame_equal(by_path, kb.validate(opened))
    assert len(by_path) > 20 and by_path["n_subjects"].max() == 8
    # the truth table as a CSV path, as `posture kb validate --truth` reads it
    t = pd.DataFrame(truth(bodies["stature_m"], bodies["mass_kg"], bodies["sex"])).assign(name=bodies["name"])
    t.to_csv(tmp_path / "truth.csv", index=False)
    pd.testing.assert_frame_equal(kb.validate(path, truth=tmp_path / "truth.csv"), kb.validate(opened, truth=t))
    # the population as a CSV path too (kb.read_anthropometry reads it)
    people = pd.DataFrame({"stature_m": [1.60, 1.70, 1.80], "mass_kg": [55.0, 68.0, 80.0],
                           "sex": ["female", "male", "male"]})
    people.to_csv(tmp_path / "people.csv", index=False)
    table, counts = kb.accommodation(path, tmp_path / "people.csv", include_extrapolated=True)
    expected, expected_counts = kb.accommodation(opened, people, include_extrapolated=True)
    pd.testing.assert_frame_equal(table, expected)
    assert counts == expected_counts and counts["n_bodies"] == 3
    with pytest.raises(TypeError, match=r"^validate: expected a KnowledgeBase \(kb\.open\(path\)\) or the path of a "
                                        r"knowledge-base file, got dict\.$"):
        kb.validate({"path": str(path)})
    with pytest.raises(TypeError, match=r"^accommodation: bodies is a list; expected a DataFrame"):
        kb.accommodation(opened, [1.7, 70.0])


# --- batch: a DataFrame manifest, Parquet, names --------------------------------------------------------------------
def table_trial(trial, trial_dir: Path, **options) -> dict:
    """A stand-in for process_trial: a 4-frame angles table from the capture's line count (no fitting; the
    command's options are taken and ignored)."""
    if not trial.capture.is_file():
        raise CaptureError(f"{trial.capture}: file not found. Check the manifest's capture column.")
    n = len(trial.capture.read_text().splitlines())
    angles = pd.DataFrame({"time_s": np.arange(4) / 100.0, "seated": [0, 1, 1, 0], "knee_l_deg": 90.0 + n})
    summary = {"trial": trial.name, "frames": 4, "subject": {"name": trial.subject_name}}
    return write_results(TrialResult(summary=summary, angles=angles), trial_dir)


def walkthrough_rows(folder: Path) -> pd.DataFrame:
    """walkthrough 9's batch: three good trials of Subject4, a missing capture, and STS1 again with grams."""
    (folder / "S4").mkdir(parents=True, exist_ok=True)
    for i, t in enumerate(("STS1", "STSAsym1", "STSweakLegs1")):
        (folder / "S4" / f"{t}.trc").write_text("x\n" * (3 + i))
    good = [dict(capture=str(folder / "S4" / f"{t}.trc"), subject="Subject4", stature_m=1.68, mass_kg=62.6,
                 sex="female", task="sit-to-stand") for t in ("STS1", "STSAsym1", "STSweakLegs1")]
    return pd.DataFrame(good + [
        dict(capture=str(folder / "nope.trc"), subject="Ghost", stature_m=1.7, mass_kg=70, sex="male", task=""),
        dict(capture=str(folder / "S4" / "STS1.trc"), subject="Heavy", stature_m=1.68, mass_kg=62600, sex="female",
             task="sit-to-stand")])


def test_read_manifest_takes_a_dataframe_as_it_reads_the_csv(tmp_path):
    """A walkthrough: read_manifest(df) raised TypeError (expected str, bytes or os.PathLike, not DataFrame)."""
    frame = walkthrough_rows(tmp_path)
    frame.to_csv(tmp_path / "m.csv", index=False)
    from_frame, from_csv = read_manifest(frame), read_manifest(tmp_path / "m.csv")
    assert [t.name for t in from_frame] == [t.name for t in from_csv] == [
        "Subject4_STS1", "STSAsym1", "STSweakLegs1", "nope", "Heavy_STS1"]
    assert [t.capture for t in from_frame] == [t.capture for t in from_csv]
    assert [t.subject for t in from_frame] == [t.subject for t in from_csv]
    assert [t.row for t in from_frame] == [0, 1, 2, 3, 4]  # the index labels (the CSV's are its lines, 2-6)
    assert [t.row for t in from_csv] == [2, 3, 4, 5, 6]
    assert from_frame[4].problem == ("the manifest DataFrame row 4: Heavy: mass_kg=62600.0 is outside 30-250 kg. "
                                     "Mass is in kilograms.")
    assert from_csv[4].problem == "m.csv row 6: Heavy: mass_kg=62600.0 is outside 30-250 kg. Mass is in kilograms."
    # the index labels a print of the frame shows, when they are unique integers
    assert [t.row for t in read_manifest(frame.iloc[[1, 3]])] == [1, 3]
    # relative paths against the current folder; empty cells (None, NaN) are not given
    rel = read_manifest(pd.DataFrame({"capture": ["a/t1.trc"], "subject": ["S1"], "stature_m": [1.62],
                                      "mass_kg": [55.0], "sex": ["f"], "static": [None], "grf": [np.nan]}))
    assert (rel[0].capture, rel[0].static, rel[0].grf, rel[0].problem) == (Path.cwd() / "a/t1.trc", None, None, None)


#: a wrong manifest frame and the one error it gets, as the same CSV gets it with its file's name
WRONG_FRAMES = [
    (pd.DataFrame({"capture": ["a.trc"], "stature_m": [1.7], "mass_kg": [70]}),
     r"^the manifest DataFrame: no column subject, sex in the header \(found capture, stature_m, mass_kg\)\. "),
    (pd.DataFrame({"capture": ["a.trc"], "subject": ["S1"], "stature_m": [1.7], "mass_kg": [70], "sex": ["f"],
                   "statik": ["s.trc"]}),
     r"^the manifest DataFrame: unknown column 'statik' \(did you mean 'static'\?\)\. "),
    (pd.DataFrame(columns=["capture", "subject", "stature_m", "mass_kg", "sex"]),
     r"^the manifest DataFrame: the manifest has no trials\. Add one row per capture file\.$"),
    (pd.DataFrame(), r"^the manifest DataFrame: the manifest is empty\. Give it the columns capture, subject, "),
]


@pytest.mark.parametrize("frame, message", WRONG_FRAMES)
def test_a_wrong_manifest_dataframe_is_one_error_naming_it(frame, message):
    with pytest.raises(BatchError, match=message) as caught:
        read_manifest(frame)
    assert "\n" not in str(caught.value)


def test_a_trial_renamed_because_of_a_row_that_cannot_run_says_why(tmp_path):
    """A walkthrough: a row with the mass in grams, of the capture STS1, renamed the good STS1 Subject4_STS1 while
    its siblings kept STSAsym1 and STSweakLegs1, and the note did not say why. The names stay a function of the
    manifest's rows (so correcting the bad row renames nothing and --resume keeps the good trial); the renamed
    trial's notes name the row that cannot run."""
    p = tmp_path / "m.csv"
    header = "capture,subject,stature_m,mass_kg,sex\n"
    good_rows = "x/STS1.trc,S4,1.68,62.6,female\nx/STSAsym1.trc,S4,1.68,62.6,female\n"
    p.write_text(header + good_rows + "x/STS1.trc,Heavy,1.68,62600,female\n")
    good, sibling, heavy = read_manifest(p)
    assert (good.name, sibling.name, heavy.name) == ("S4_STS1", "STSAsym1", "Heavy_STS1")
    assert heavy.problem.startswith("m.csv row 4: Heavy: mass_kg=62600.0 is outside 30-250 kg.")
    assert good.notes == (
        "row 4 has the same trial name 'STS1' and cannot run; the names are given as if it ran, so correcting it "
        "renames no trial (--resume keeps this one)",
        "trial name 'STS1' is another row's too: this row's folder and name are 'S4_STS1'")
    assert sibling.notes == () and heavy.notes[-1] == (
        "trial name 'STS1' is another row's too: this row's folder and name are 'Heavy_STS1'")
    # the row corrected: the same names, and the good trial's notes no longer speak of a row that cannot run
    p.write_text(header + good_rows + "x/STS1.trc,Heavy,1.68,62.6,female\n")
    fixed = read_manifest(p)
    assert [t.name for t in fixed] == ["S4_STS1", "STSAsym1", "Heavy_STS1"] and all(t.problem is None for t in fixed)
    assert fixed[0].notes == ("trial name 'STS1' is another row's too: this row's folder and name are 'S4_STS1'",)
    # two rows that cannot run are named together
    p.write_text(header + good_rows + "x/STS1.trc,Heavy,1.68,62600,female\ny/STS1.trc,Tall,175,70,male\n")
    assert read_manifest(p)[0].notes[0].startswith("rows 4, 5 have the same trial name 'STS1' and cannot run; the "
                                                   "names are given as if they ran, so correcting them renames no trial")


def test_run_batch_writes_the_parquet_tables_as_the_cli_does(tmp_path):
    """A walkthrough: run_batch had no parquet= (the CLI's --parquet needed write_batch_parquet by hand)."""
    trials = read_manifest(walkthrough_rows(tmp_path))
    table = run_batch(trials, tmp_path / "out", table_trial, progress=False, parquet=True)
    assert list(table["status"]) == ["ok", "ok", "ok", "failed", "failed"]
    assert list(table["trial"]) == ["Subject4_STS1", "STSAsym1", "STSweakLegs1", "nope", "Heavy_STS1"]
    written = table.attrs["parquet"]
    assert written == {"angles": tmp_path / "out" / "parquet" / "angles.parquet"}
    angles = pd.read_parquet(written["angles"])
    assert list(angles.columns) == list(COLUMNS)
    assert sorted(set(angles["trial"])) == ["STSAsym1", "STSweakLegs1", "Subject4_STS1"]  # failed rows left out
    assert set(angles["subject"]) == {"Subject4"} and len(angles) == 3 * 4
    knee = angles.groupby("trial")["value"].first().to_dict()
    assert knee == {"Subject4_STS1": 93.0, "STSAsym1": 94.0, "STSweakLegs1": 95.0}
    assert list(angles[angles["trial"] == "STSAsym1"]["seated"]) == [False, True, True, False]
    plain = run_batch(trials, tmp_path / "plain", table_trial, progress=False)
    assert "parquet" not in plain.attrs and not (tmp_path / "plain" / "parquet").exists()
    # one folder given as a str is that batch's trials, not the characters of its name
    again = write_batch_parquet(str(tmp_path / "plain"), tmp_path / "again")
    in_order = ["trial", "frame", "quantity"]  # the folder's trials come sorted by name, the summary's in its order
    pd.testing.assert_frame_equal(pd.read_parquet(again["angles"]).sort_values(in_order, ignore_index=True),
                                  angles.sort_values(in_order, ignore_index=True))


def test_run_batch_takes_the_manifest_itself(tmp_path):
    """run_batch("m.csv", out) met AttributeError: 'str' object has no attribute 'duplicate_of'."""
    frame = walkthrough_rows(tmp_path)
    frame.to_csv(tmp_path / "m.csv", index=False)
    by_frame = run_batch(frame, tmp_path / "a", table_trial, progress=False)
    by_path = run_batch(str(tmp_path / "m.csv"), tmp_path / "b", table_trial, progress=False)
    assert list(by_frame["status"]) == list(by_path["status"]) == ["ok", "ok", "ok", "failed", "failed"]
    assert list(by_frame["trial"]) == list(by_path["trial"])
    with pytest.raises(TypeError, match=r"^run_batch: trials holds a str; expected the Trials of read_manifest, or a "
                                        r"manifest \(the path of a CSV, or a DataFrame\)\.$"):
        run_batch([str(tmp_path / "m.csv")], tmp_path / "c", table_trial, progress=False)


def test_batch_command_prints_the_parquet_files_run_batch_wrote(tmp_path, capsys, monkeypatch):
    """The CLI's --parquet goes through run_batch(parquet=True): the same files, named on stdout."""
    import posture.batch

    frame = walkthrough_rows(tmp_path).iloc[:3]
    frame.to_csv(tmp_path / "m.csv", index=False)
    seen = {}
    real = posture.batch.run_batch

    def spy(trials, out_dir, trial_fn=None, **kw):
        seen.update(kw)
        return real(trials, out_dir, table_trial, **kw)

    monkeypatch.setattr(posture.batch, "run_batch", spy)
    code = main(["batch", str(tmp_path / "m.csv"), "--out", str(tmp_path / "out"), "--parquet", "--no-progress"])
    out, err = capsys.readouterr()
    assert code == 0 and seen["parquet"] is True, err
    assert out.splitlines()[-1] == f"Parquet: {(tmp_path / 'out' / 'parquet' / 'angles.parquet').resolve()}"


# --- vibration: labelled results ------------------------------------------------------------------------------------
def test_iso2631_result_has_the_cli_json_name_of_the_weighted_rms(tmp_path, capsys):
    """A walkthrough: Iso2631Result.aw_ms2 is 'rms_ms2' in `posture vibration evaluate --json` (docs/json.md)."""
    fs = 200.0
    t = np.arange(int(20 * fs)) / fs
    z = 0.8 * np.sin(2 * np.pi * 5.0 * t)
    r = iso2631.evaluate(z, fs, "Wk")
    assert r.rms_ms2 == r.aw_ms2 == pytest.approx(0.8 / np.sqrt(2) * abs(iso2631.weighting_response("Wk", [5.0])[0]),
                                                  rel=5e-3)
    assert r._fields == ("aw_ms2", "vdv_ms175", "mtvv_ms2", "crest_factor", "comfort")  # the tuple is unchanged
    pd.DataFrame({"time_s": t, "z_ms2": z}).to_csv(tmp_path / "accel.csv", index=False)
    assert main(["vibration", "evaluate", str(tmp_path / "accel.csv"), "--json"]) == 0
    block = json.loads(capsys.readouterr().out)["z"]
    assert block["rms_ms2"] == pytest.approx(r.rms_ms2, rel=1e-12)
    assert (block["vdv_ms175"], block["comfort"]) == (pytest.approx(r.vdv_ms175, rel=1e-12), r.comfort)


def test_transmissibility_table_labels_the_columns_by_mass():
    model = FiveDOF.for_subject(Subject(1.68, 62.6, "female"))
    f = np.geomspace(0.5, 20.0, 7)
    table = model.transmissibility_table(f)
    assert list(table.columns) == ["frequency_hz", "head", "torso", "lower_torso", "leg_l", "leg_r"]
    assert table.shape == (7, 6) and table["head"].dtype == np.complex128
    np.testing.assert_array_equal(table["frequency_hz"], f)
    np.testing.assert_array_equal(table[list(model.mass_names)].to_numpy(), model.transmissibility(f))
    # one mass, 1-DOF: |T| = sqrt((k^2 + (wc)^2) / ((k - m w^2)^2 + (wc)^2)) at 2 Hz
    one = LumpedModel({"body": 10.0}, (Link("body", "base", "k", "c"),), {"k": 1.0e4, "c": 100.0})
    w = 2 * np.pi * 2.0
    expected = np.sqrt((1e8 + (w * 100) ** 2) / ((1e4 - 10 * w**2) ** 2 + (w * 100) ** 2))
    assert abs(one.transmissibility_table([2.0])["body"].iloc[0]) == pytest.approx(expected, rel=1e-12)


def test_resonances_are_named_tuples_that_still_unpack():
    from posture.vibration import Resonance

    m, k, c = 10.0, 1.0e4, 100.0
    one = LumpedModel({"body": m}, (Link("body", "base", "k", "c"),), {"k": k, "c": c})
    r = one.resonances()["body"]
    assert isinstance(r, Resonance) and r._fields == ("frequency_hz", "magnitude")
    f_peak, peak = r  # existing callers unpack (freq, peak)
    assert (f_peak, peak) == (r.frequency_hz, r.magnitude) == (r[0], r[1])
    # the 1-DOF peak of base excitation: f_n sqrt(sqrt(1 + 8 zeta^2) - 1) / (2 zeta), and |T| there
    zeta = c / (2 * np.sqrt(k * m))
    f_n = np.sqrt(k / m) / (2 * np.pi)
    assert r.frequency_hz == pytest.approx(f_n * np.sqrt(np.sqrt(1 + 8 * zeta**2) - 1) / (2 * zeta), rel=1e-4)
    assert r.magnitude == pytest.approx(abs(one.transmissibility([r.frequency_hz])[0, 0]), rel=1e-12)
    res = FiveDOF.for_subject(Subject(1.68, 62.6, "female")).resonances()
    assert list(res) == ["head", "torso", "lower_torso", "leg_l", "leg_r"]
    assert all(isinstance(v, Resonance) for v in res.values())
    assert json.loads(json.dumps(res["head"])) == [res["head"].frequency_hz, res["head"].magnitude]  # JSON as before


def test_the_manifest_row_type_is_exported_from_posture():
    import posture
    import posture.batch

    assert posture.Trial is posture.batch.Trial
    assert "Trial" in posture.__all__ or "Trial" in dir(posture)
