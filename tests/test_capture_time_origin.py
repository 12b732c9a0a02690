"""A capture keeps its recording's clock: a slice, a TRC cut in the capture software and a C3D that does not
start at frame 1 have ``time_s`` on the clock of the file they come from, the force plates are sampled at those
times, and ``write_trc`` / ``write_c3d`` keep them.

A walkthrough found STS1's frames 500-900 (``capture.frames(500, 900)``) analysed with STS1's GRF at
``time_s`` 0-4 s instead of 5-9 s: the plates were read 5 s off (442 N on the feet) and the quality gate
blamed the GRF file. Measured after the fix: the feet's forces of the slice equal the full trial's on
frames 500-900 to 0.0 N on every frame, edges included (the plates' forces are taken as measured; the
motion's filter edges only decide which foot a plate is given to, and they do not change it here).
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from _paths import MOCAP, STS1
from posture.io import read_capture, read_grf, read_mot, write_c3d, write_mot, write_trc
from posture.io.capture import CaptureWarning
from posture.types import Capture
from skeletons.errors import CaptureError

GRF = MOCAP / "nimblephysics/data/grf/Subject4/ID/STS1_grf.mot"
PIG = MOCAP / "BTKData/Input/C3DSamples/PiG/PiG_Motion-FlatFoot-Full.c3d"
#: foot forces of a slice against the whole trial's, N (measured: 0.0)
TOL_N = 1e-6


def _capture(n_frames: int = 30, rate_hz: float = 100.0, **kw) -> Capture:
    rng = np.random.default_rng(0)
    return Capture(labels=("A", "B"), positions_m=rng.uniform(-1, 1, (n_frames, 2, 3)), rate_hz=rate_hz, **kw)


def _quiet(path, **kw) -> Capture:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CaptureWarning)
        return read_capture(path, **kw)


def _retime(path, frame, time) -> None:
    """Rewrite a TRC's Frame# and Time cells: ``frame(i)`` and ``time(i)`` (text) for data row i."""
    lines = path.read_text().splitlines()
    for i in range(6, len(lines)):
        cells = lines[i].split("\t")
        cells[0], cells[1] = frame(i - 6), time(i - 6)
        lines[i] = "\t".join(cells)
    path.write_text("\n".join(lines) + "\n")


def test_time_s_is_the_clock_of_the_frame_numbers_and_a_slice_keeps_it():
    c = _capture(first_frame=147)
    np.testing.assert_array_equal(c.time_s, (147 + np.arange(30)) / 100.0)
    assert c.time_s[0] == 1.47
    whole = _capture()
    np.testing.assert_array_equal(whole.time_s, np.arange(30) / 100.0)  # a whole trial: as before, bit for bit
    part = whole.frames(10, 20)
    assert part.first_frame == 10 and part.time_origin_s == 0.0
    np.testing.assert_array_equal(part.time_s, whole.time_s[10:20])  # the same numbers, not just close ones
    np.testing.assert_array_equal(part.frames(2, 5).time_s, whole.time_s[12:15])
    np.testing.assert_array_equal(whole.frames(-5, 30).time_s, whole.time_s[-5:])  # Python's slice rules
    assert whole.frames(20, 10).n_frames == 0
    shifted = _capture(time_origin_s=5.0)
    np.testing.assert_allclose(shifted.frames(3, 6).time_s, 5.0 + np.arange(3, 6) / 100.0, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(shifted.select(["B"]).time_s, shifted.time_s)


def test_a_time_origin_that_is_not_a_number_is_refused():
    with pytest.raises(CaptureError, match=r"^capture: time_origin_s=nan is not a number of seconds\. Give the "
                                           r"recording's clock at its frame 0"):
        _capture(time_origin_s=float("nan"))


def test_a_trc_cut_at_time_5_reads_on_the_full_trials_clock(tmp_path):
    full = read_capture(STS1)
    assert full.time_s[0] == 0.0 and full.time_origin_s == 0.0 and full.first_frame == 0
    path = write_trc(tmp_path / "cut.trc", full.frames(500, 900), opensim_axes=True)  # as the capture software cuts it
    row = path.read_text().splitlines()[6].split("\t")
    assert row[:2] == ["501", "5"]  # Frame# 501 at Time 5: the slice's frame numbers and clock
    cut = read_capture(path)
    assert cut.first_frame == 500 and cut.time_origin_s == 0.0
    np.testing.assert_array_equal(cut.time_s, full.time_s[500:900])
    assert not [n for n in cut.notes if "Time column" in n]


def test_the_time_column_is_the_clock_when_it_does_not_follow_the_frame_numbers(tmp_path):
    full = read_capture(STS1)
    path = write_trc(tmp_path / "renumbered.trc", full.frames(500, 900), opensim_axes=True)
    _retime(path, lambda i: str(i + 1), lambda i: f"{5.0 + i / 100:.4f}")  # a cut renumbered from 1, Time kept
    renumbered = read_capture(path)
    assert renumbered.first_frame == 0 and renumbered.time_origin_s == 5.0
    np.testing.assert_allclose(renumbered.time_s, full.time_s[500:900], rtol=0, atol=1e-12)
    note = "the Time column starts at 5.0000 s at Frame# 1, not at 0 s: time_s follows the Time column"
    assert note in renumbered.notes
    _retime(path, lambda i: str(i + 501), lambda i: f"{i / 100:.4f}")  # Frame# 501 at Time 0 (the old write_trc)
    old = read_capture(path)
    assert old.first_frame == 500 and old.time_origin_s == -5.0 and old.time_s[0] == 0.0
    assert any(n.startswith("the Time column starts at 0.0000 s at Frame# 501") for n in old.notes)


def test_a_time_column_rounded_to_its_printed_digits_keeps_the_frame_numbers_clock(tmp_path):
    """60 Hz printed to 4 decimals: 8.3333 s at Frame# 501 is frame 500's 8.33333... s, not an offset."""
    c = _capture(rate_hz=60.0, first_frame=500)
    path = write_trc(tmp_path / "rounded.trc", c)
    _retime(path, lambda i: str(501 + i), lambda i: f"{(500 + i) / 60:.4f}")
    back = read_capture(path, up_axis="z")
    assert back.first_frame == 500 and back.time_origin_s == 0.0
    np.testing.assert_array_equal(back.time_s, c.time_s)


def test_write_trc_of_a_slice_round_trips_its_frames_and_times(tmp_path):
    c = _capture(n_frames=200, first_frame=20)
    for part in (c.frames(50, 120), _capture(time_origin_s=2.5).frames(4, 9)):
        for opensim_axes in (False, True):
            path = write_trc(tmp_path / "part.trc", part, opensim_axes=opensim_axes)
            rows = [line.split("\t")[:2] for line in path.read_text().splitlines()[6:]]
            assert [int(f) for f, _ in rows] == list(part.first_frame + 1 + np.arange(part.n_frames))
            np.testing.assert_allclose([float(t) for _, t in rows], part.time_s, rtol=1e-8, atol=0)
            back = read_capture(path, up_axis="y" if opensim_axes else "z")
            assert back.first_frame == part.first_frame
            assert back.time_origin_s == pytest.approx(part.time_origin_s, abs=1e-12)
            np.testing.assert_allclose(back.time_s, part.time_s, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(read_capture(write_trc(tmp_path / "p.trc", c.frames(50, 120)), up_axis="z").time_s,
                                  c.time_s[50:120])  # the frame numbers' clock: exactly


def test_write_c3d_keeps_the_clock_in_the_first_frame(tmp_path):
    c = _capture(n_frames=200)
    back = _quiet(write_c3d(tmp_path / "part.c3d", c.frames(50, 120)), up_axis="z")
    assert back.first_frame == 50
    np.testing.assert_array_equal(back.time_s, c.time_s[50:120])
    shifted = _capture(time_origin_s=5.0)  # a whole number of frames: folded into the first frame
    back = _quiet(write_c3d(tmp_path / "shifted.c3d", shifted), up_axis="z")
    assert back.first_frame == 500
    np.testing.assert_allclose(back.time_s, shifted.time_s, rtol=0, atol=1e-12)
    with pytest.warns(CaptureWarning, match=r"odd\.c3d: a C3D keeps time only as its first frame / rate; the "
                                            r"capture's clock starts at 0\.005 s.*Write a TRC"):
        write_c3d(tmp_path / "odd.c3d", _capture(time_origin_s=0.005))


def test_a_wide_csv_starts_at_its_time_column(tmp_path):
    path = tmp_path / "wide.csv"
    t = 3.0 + np.arange(20) / 50.0
    path.write_text("time_s,LASI_x,LASI_y,LASI_z,RASI_x,RASI_y,RASI_z\n" +
                    "".join(f"{x:.2f},0.1,0.2,1.0,0.1,-0.1,1.0\n" for x in t))
    c = _quiet(path, up_axis="z", units="m")
    assert c.first_frame == 0 and c.time_origin_s == 3.0
    np.testing.assert_allclose(c.time_s, t, rtol=0, atol=1e-12)


def test_a_c3d_and_its_force_platforms_share_the_c3d_clock():
    """PiG_Motion starts at frame 148 (first_frame 147) at 100 Hz: markers and plates both start at 1.47 s,
    and every marker time is one of the plates' 1000 Hz sample times exactly."""
    capture = read_capture(PIG)
    assert capture.first_frame == 147 and capture.time_s[0] == 1.47
    time, _ = read_grf(PIG)
    assert time[0] == capture.time_s[0] and time[1] - time[0] == pytest.approx(1e-3)
    assert np.isin(capture.time_s, time).all()


# --- the walkthrough's case, end to end: analyse_trial with the GRF -------------------------------------------


def _analyse(capture, skeleton, grf):
    """``posture.analyse_trial``, its analysis warnings (held joints, the GRF's length) not shown: the
    summary's reasons are what is tested."""
    from posture.process import analyse_trial

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return analyse_trial(capture, skeleton, grf=grf)


@pytest.fixture(scope="module")
def sts1():
    from posture.scale import skeleton_for
    from skeletons import Subject

    skeleton = skeleton_for(Subject(1.68, 62.6, "female"))
    capture = read_capture(STS1)
    return capture, skeleton, _analyse(capture, skeleton, grf=GRF)


def _feet(contacts):
    return contacts[[c for c in contacts.columns if c.startswith("foot_") and "_f" in c]].to_numpy(float)


@pytest.mark.slow
def test_a_slice_with_the_trials_grf_gets_the_full_trials_foot_forces(sts1):
    capture, skeleton, full = sts1
    part = _analyse(capture.frames(500, 900), skeleton, grf=GRF)
    for table in ("angles", "torques", "contacts", "residuals"):
        np.testing.assert_array_equal(getattr(part, table)["time_s"], full.contacts["time_s"][500:900])
    assert part.contacts["time_s"].iloc[0] == 5.0
    diff = np.abs(_feet(part.contacts) - _feet(full.contacts)[500:900])
    assert diff.max() <= TOL_N, f"foot forces differ by up to {diff.max():.3g} N"  # was 442 N
    assert _feet(part.contacts)[:, 2].max() > 100.0  # the plates are loaded on these frames
    assert not [r for r in part.summary["status_reasons"] if "cover" in r]
    # a cut of a longer recording is shorter than its plates by nature: the GRF file is not blamed
    assert not [r for r in part.summary["status_reasons"] if "belongs to this trial" in r], part.summary["status_reasons"]
    from posture.quality import GateCriteria, _grf_reasons

    uncut = {"grf_s": 14.0, "capture_s": 4.0, "coverage": 1.0, "capture_start_s": 0.0}  # another trial's longer plates
    assert any("belongs to this trial" in r for r in _grf_reasons(uncut, GateCriteria.default()))


@pytest.mark.slow
def test_a_trc_cut_at_time_5_aligns_with_the_trials_grf(sts1, tmp_path):
    capture, skeleton, full = sts1
    path = write_trc(tmp_path / "sts1_cut_t5.trc", capture.frames(500, 900), opensim_axes=True)  # the GRF's axes
    cut = read_capture(path)
    part = _analyse(cut, skeleton, grf=GRF)
    assert part.angles["time_s"].iloc[0] == 5.0
    diff = np.abs(_feet(part.contacts) - _feet(full.contacts)[500:900])
    assert diff.max() <= TOL_N, f"foot forces differ by up to {diff.max():.3g} N"  # was 427 N


@pytest.mark.slow
def test_a_grf_that_does_not_cover_the_capture_still_says_so(sts1, tmp_path):
    capture, skeleton, _ = sts1
    table = read_mot(GRF)
    early = write_mot(tmp_path / "early_grf.mot", table[table["time"] <= 3.0].reset_index(drop=True), in_degrees=False)
    part = _analyse(capture.frames(500, 600), skeleton, grf=early)  # 5-6 s: after the plates stopped
    assert any(r.startswith("the force plates cover 0% of the capture") for r in part.summary["status_reasons"])
    assert np.abs(_feet(part.contacts)).max() == 0.0  # no measured load outside the recording
