"""``posture inspect``: one row per file, --json objects with the agreed keys, bad files keep their row.

Run in-process through ``posture.cli.main`` (the subprocess route is tested in test_capture_garbage_in.py)."""
import json
import shutil
from types import SimpleNamespace

import pytest

from _paths import MOCAP, STS1
from posture.io import inspect_file
from posture.cli import main

TRC_DIR = MOCAP / "BTKData/Input/TRCSamples"
MIPS = MOCAP / "BTKData/Input/C3DSamples/c3d.org/sample01/Eb015si.c3d"
BAD = MOCAP / "BTKData/Input/C3DSamples/c3d.org/sample18/bad_parameter_section.c3d"
KEYS = {"file", "format", "reader", "vendor", "rate_hz", "frames", "markers", "units", "up_axis", "missing_fraction",
        "markerset", "unmatched", "error"}


@pytest.fixture
def cli(capsys):
    def run(*args):
        code = main(["inspect", *map(str, args)])
        out = capsys.readouterr()
        return SimpleNamespace(returncode=code, stdout=out.out, stderr=out.err)
    return run


def test_inspect_file_row_for_a_good_and_a_bad_file():
    row = inspect_file(STS1)
    assert KEYS <= set(row)
    assert (row["format"], row["rate_hz"], row["frames"], row["markers"]) == ("trc", 100.0, 1399, 51)
    assert (row["units"], row["up_axis"], row["markerset"], row["unmatched"]) == ("m", "+y", "opencap", [])
    assert row["missing_fraction"] == 0.0 and row["error"] is None and row["reader"] == "posture TRC reader"
    mips = inspect_file(MIPS)  # SGI/MIPS storage: ezc3d refuses it, the c3d package reads it
    assert (mips["reader"], mips["frames"], mips["markers"], mips["error"]) == ("c3d 0.6.0", 450, 26, None)
    bad = inspect_file(BAD)
    assert bad["error"].startswith("bad_parameter_section.c3d: corrupt parameter section") and bad["frames"] is None
    assert bad["format"] == "c3d" and bad["reader"] is None


def test_duplicate_labels_say_which_copy_has_the_samples_not_to_run_inspect(cli):
    """type-2a.c3d's warning under the table told the user to 'check which is which with posture inspect'."""
    r = cli(MOCAP / "BTKData/Input/C3DSamples/c3d.org/sample10/type-2a.c3d")
    [line] = [l for l in r.stderr.splitlines() if "duplicate marker labels" in l]
    assert line.endswith("RANK_2, RKNE_2, LANK_2, LKNE_2 have no samples and are left out, and posture reads the "
                         "first of each, which has its samples (RANK, RKNE, LKNE, LANK, 130 of 360 frames each): "
                         "nothing to do.")
    assert "posture inspect" not in line


def test_json_over_a_folder(tmp_path, cli):
    folder = tmp_path / "trials"
    shutil.copytree(TRC_DIR, folder)
    (folder / "notes.txt").write_text("not a capture")      # not walked
    (folder / "empty.csv").touch()                            # walked, fails
    r = cli(folder, "--json")
    assert r.returncode == 2
    doc = json.loads(r.stdout)
    assert doc["schema"] == 1
    rows = doc["rows"]
    names = [row["file"].rsplit("/", 1)[-1] for row in rows]
    assert names == ["10002-20130626160334-Unnamed.trc", "Anto.trc", "Gait.trc", "T.trc", "empty.csv"]
    for row in rows:
        assert KEYS <= set(row)
    by_name = dict(zip(names, rows))
    gait = by_name["Gait.trc"]
    assert (gait["frames"], gait["markers"], gait["rate_hz"], gait["markerset"]) == (487, 33, 100.0, "helen_hayes")
    assert gait["missing_fraction"] == pytest.approx(0.455, abs=0.01) and gait["error"] is None
    assert by_name["Anto.trc"]["unmatched"][:2] == ["R.Poignee", "R.Dossier"]
    assert by_name["empty.csv"]["error"].startswith("empty.csv: the file is empty")
    # an unreadable file's row has every key docs/json.md lists (a walkthrough: r['warnings'] raised KeyError)
    assert set(by_name["empty.csv"]) == set(gait) and by_name["empty.csv"]["warnings"] == []
    assert r.stderr.strip().splitlines() == [f"posture: {by_name['empty.csv']['error']}"]


def test_table_has_one_row_per_file_and_exit_0_when_all_read(cli):
    r = cli(STS1, TRC_DIR / "Anto.trc")
    # the reader's warnings, which the JSON rows carry and the table has no room for, are on stderr
    assert r.returncode == 0 and r.stderr == ("posture: warning: Anto.trc: up axis +z guessed from the floor (every "
                                              "marker above the lab origin on this axis only); give the up axis "
                                              "(--up-axis, or a manifest's up_axis column) to be sure.\n")
    lines = r.stdout.strip().splitlines()
    assert len(lines) == 3 and lines[0].split()[:5] == ["file", "format", "reader", "vendor", "rate_hz"]
    assert lines[1].split()[1:7] == ["trc", "posture-TRC", "AddBiomechanics", "100", "1399", "51"]
    assert "isb" in lines[2] and "10: R.Poignee" in lines[2]


def test_table_and_json_name_the_reader_of_each_file(cli):
    """ezc3d reads Intel and DEC storage; SGI/MIPS storage (which ezc3d 1.7.2 refuses) goes to the c3d package."""
    base = MOCAP / "BTKData/Input/C3DSamples/c3d.org/sample01"
    r = cli(base / "Eb015pr.c3d", base / "Eb015vi.c3d", MIPS, "--json")
    assert [row["reader"] for row in json.loads(r.stdout)["rows"]] == ["ezc3d 1.7.2", "ezc3d 1.7.2", "c3d 0.6.0"]
    r = cli(base / "Eb015pr.c3d", MIPS)
    assert [line.split()[2] for line in r.stdout.strip().splitlines()[1:]] == ["ezc3d-1.7.2", "c3d-0.6.0"]


def test_no_capture_files_found(tmp_path, cli):
    r = cli(tmp_path)
    assert r.returncode == 2 and r.stderr.startswith("posture: no .c3d, .trc or .csv files found")


def test_a_glob_lists_each_capture_once_and_skips_other_files(tmp_path, cli):
    """``posture inspect dir/**/*`` names folders, captures and readme files, some twice."""
    (tmp_path / "sub").mkdir()
    shutil.copy(TRC_DIR / "Anto.trc", tmp_path / "sub" / "Anto.trc")
    (tmp_path / "sub" / "readme.txt").write_text("about the data")
    r = cli(tmp_path, tmp_path / "sub", tmp_path / "sub" / "Anto.trc", tmp_path / "sub" / "readme.txt", "--json")
    assert r.returncode == 0
    assert [row["file"].rsplit("/", 1)[-1] for row in json.loads(r.stdout)["rows"]] == ["Anto.trc"]
    assert r.stderr == "posture: skipped 1 files that are not .c3d, .trc or .csv (readme.txt).\n"


def test_a_walk_skips_dot_folders_and_installed_packages(tmp_path, cli):
    """Run in a project folder, ``posture inspect .`` lists the captures, not the CSVs of .venv or site-packages."""
    for sub in ("trials", ".venv/lib/python3.11/site-packages/numpy", "lib/site-packages/pkg", ".git", "x/__pycache__"):
        (tmp_path / sub).mkdir(parents=True)
        shutil.copy(TRC_DIR / "Anto.trc", tmp_path / sub / "Anto.trc")
    r = cli(tmp_path, "--json")
    assert r.returncode == 0, r.stderr
    assert [row["file"] for row in json.loads(r.stdout)["rows"]] == [str(tmp_path / "trials/Anto.trc")]


def test_a_csv_without_marker_columns_is_not_a_capture(tmp_path, cli):
    """A vibration record (time_s, z_ms2) used to be listed as a capture with 0 markers."""
    (tmp_path / "seat_z.csv").write_text("time_s,z_ms2\n0.0,0.0\n0.005,-0.004\n0.010,0.002\n")
    r = cli(tmp_path / "seat_z.csv")
    assert r.returncode == 2
    assert r.stderr.startswith("posture: seat_z.csv: no marker columns (columns: time_s, z_ms2); a capture needs "
                               "<marker>_x, <marker>_y, <marker>_z columns.")


def test_a_walk_skips_tables_that_are_not_captures_and_a_results_file_named_alone_says_what_it_is(tmp_path, cli):
    """A walkthrough: 'posture inspect' of a batch's --out folder listed every results CSV and the manifest
    as a broken capture ('no marker columns ... Write a header time_s,<marker>_x ...'), exit 2."""
    from posture.atomic import write_json

    trial = tmp_path / "out" / "T1"
    trial.mkdir(parents=True)
    (trial / "angles.csv").write_text("time_s,seated,knee_l_deg\n0.0,1,80.0\n0.01,1,80.1\n")
    (trial / "torques.csv").write_text("time_s,torque_knee_l_nm\n0.0,1.0\n0.01,1.1\n")
    write_json(trial / "summary.json", {"schema": 2, "status": "ok", "capture": {"file": "/data/S01.c3d"}})
    (tmp_path / "out" / "manifest.csv").write_text("capture,subject,stature_m,mass_kg,sex\nS01.c3d,S01,1.7,70,male\n")
    (tmp_path / "out" / "semi.csv").write_text("time_s;LASI_x;LASI_y;LASI_z\n0;1;2;3\n")  # a capture, badly saved
    (tmp_path / "out" / "part.csv").write_text("time_s,LASI_x,LASI_y\n0,1,2\n0.01,1,2\n")  # a broken capture: listed
    (tmp_path / "out" / "quoted.csv").write_text('"time_s","LASI_x ","LASI_y ","LASI_z "\n0,1,2,3\n0.01,1,2,3\n')
    shutil.copy(TRC_DIR / "Anto.trc", tmp_path / "out" / "Anto.trc")
    r = cli(tmp_path / "out", "--json")
    assert r.returncode == 2  # semi.csv stays in, with its separator's error
    assert [row["file"].rsplit("/", 1)[-1] for row in json.loads(r.stdout)["rows"]] == ["Anto.trc", "part.csv",
                                                                                      "quoted.csv", "semi.csv"]
    assert r.stderr.splitlines()[0] == ("posture: skipped 3 .csv tables whose header names no marker (angles.csv, ...): "
                                        "not captures (results, manifests); name one alone to see why.")
    rows = json.loads(r.stdout)["rows"]
    assert "semicolons" in rows[3]["error"] and "lacks some of its _x/_y/_z columns" in rows[1]["error"]
    assert rows[2]["error"] is None and rows[2]["markers"] == 1  # a quoted header with a space reads
    r = cli(trial / "angles.csv")
    assert r.returncode == 2 and r.stderr == (
        "posture: angles.csv: a results file of 'posture process' (joint angles over time (the 20 angles)), not a "
        f"capture. Its capture was /data/S01.c3d; to look at the results, run 'posture view {trial}'.\n")
    r = cli(trial)
    assert r.returncode == 2 and r.stderr.splitlines()[-1] == (
        "posture: no capture files under the paths given, only tables that name no marker; a results folder opens "
        "with 'posture view FOLDER'.")
