"""Missing samples (NaN, empty cells, exact zeros, residual < 0), duplicate labels, and gap filling."""
import warnings

import numpy as np
import pytest

from _paths import MOCAP
from posture.io import CaptureWarning, read_capture, write_c3d, write_trc
from posture.io.fill import fill_gaps, gap_runs
from posture.types import Capture


def _capture(positions, labels=None):
    labels = labels or [f"M{j}" for j in range(positions.shape[1])]
    return Capture(labels=tuple(labels), positions_m=positions, rate_hz=100.0)


def _smooth(n_frames=200, n_markers=2):
    t = np.arange(n_frames) / 100.0
    p = np.stack([np.stack([0.3 * np.sin(2 * np.pi * 0.5 * t + j), 0.2 * np.cos(2 * np.pi * 0.3 * t) + j,
                            1.0 + 0.1 * t], axis=1) for j in range(n_markers)], axis=1)
    return p


def test_gap_runs_are_interior_only():
    missing = np.array([1, 0, 0, 1, 1, 0, 1, 0, 1, 1], bool)
    assert gap_runs(missing) == [(3, 5), (6, 7)]


def test_short_gaps_filled_by_spline_long_gaps_kept():
    truth = _smooth()
    p = truth.copy()
    p[50:54, 0] = np.nan      # 4 frames: filled
    p[100:130, 0] = np.nan    # 30 frames: too long, stays missing
    p[:3, 1] = np.nan         # leading gap: never extrapolated
    filled_p, filled = fill_gaps(p, 10)
    assert filled.sum() == 4 and filled[50:54, 0].all()
    np.testing.assert_allclose(filled_p[50:54, 0], truth[50:54, 0], atol=1e-5)
    assert np.isnan(filled_p[100:130, 0]).all() and np.isnan(filled_p[:3, 1]).all()
    np.testing.assert_array_equal(filled_p[~np.isnan(p)], p[~np.isnan(p)])  # measured samples untouched


def test_read_capture_fills_and_flags(tmp_path):
    p = _smooth()
    p[20:25, 1] = np.nan
    p[60:100, 1] = np.nan
    path = write_trc(tmp_path / "gaps.trc", _capture(p))
    c = read_capture(path, up_axis="z", fill_gap_frames=5)
    assert c.filled.sum() == 5 and c.filled[20:25, 1].all()
    assert "filled 5 samples in gaps of at most 5 frames (cubic spline)" in c.notes
    assert np.isnan(c.positions_m[60:100, 1]).all()
    assert not c.missing[20:25, 1].any() and c.missing[60:100, 1].all()
    np.testing.assert_allclose(c.positions_m[20:25, 1], _smooth()[20:25, 1], atol=1e-5)


def test_real_motion_analysis_gaps_fill_only_up_to_the_limit():
    c0 = read_capture(MOCAP / "BTKData/Input/TRCSamples/Gait.trc")
    c = read_capture(MOCAP / "BTKData/Input/TRCSamples/Gait.trc", fill_gap_frames=10)
    assert c.filled.sum() > 0
    assert (c0.missing & ~c.missing).sum() == c.filled.sum()       # every filled sample was missing
    for j in range(c.n_markers):
        for a, b in gap_runs(c0.missing[:, j]):
            assert c.filled[a:b, j].all() == (b - a <= 10)


def test_exact_zeros_and_empty_cells_are_missing(tmp_path):
    p = _smooth(20, 3)
    path = tmp_path / "z.trc"
    write_trc(path, _capture(p))
    lines = path.read_text().splitlines()
    cells = lines[6].split("\t")
    cells[2:5] = ["0", "0.0", "0.000"]          # marker 1, frame 1: exact zeros
    lines[6] = "\t".join(cells)
    cells = lines[7].split("\t")
    cells[5:8] = ["", "", ""]                   # marker 2, frame 2: empty cells
    lines[7] = "\t".join(cells)
    path.write_text("\r\n".join(lines) + "\r\n")  # and CRLF, as Motion Analysis writes
    c = read_capture(path, up_axis="z")
    assert c.missing[0, 0] and c.missing[1, 1] and c.missing.sum() == 2
    assert "1 samples at exactly (0, 0, 0) treated as missing" in c.notes
    assert c.metadata["line_endings"] == "CRLF"


def test_c3d_residual_below_zero_is_missing(tmp_path):
    p = _smooth(30, 2)
    p[5:9, 0] = np.nan
    path = write_c3d(tmp_path / "r.c3d", _capture(p))
    c = read_capture(path)
    np.testing.assert_array_equal(c.missing[:, 0], np.isin(np.arange(30), range(5, 9)))


def test_duplicate_labels_renamed_with_a_warning(tmp_path):
    path = write_trc(tmp_path / "dup.trc", _capture(_smooth(10, 3), ["LASI", "Subject:LASI", "probe"]))
    with pytest.warns(CaptureWarning, match=r"dup\.trc: 1 duplicate marker labels renamed \(LASI->LASI_2\)"):
        c = read_capture(path, up_axis="z")
    assert c.labels == ("LASI", "LASI_2", "probe")
    assert c.metadata["original_labels"] == ["LASI", "Subject:LASI", "probe"]
    assert c.metadata["unmatched"] == ["LASI_2", "probe"]


def test_duplicates_in_a_real_c3d():
    """type-2a.c3d's second RANK, RKNE, LANK and LKNE are empty: the warning says so and that nothing is to be done
    (it sent the user to 'posture inspect', the command that printed it, and did not say which copy was which)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        c = read_capture(MOCAP / "BTKData/Input/C3DSamples/c3d.org/sample10/type-2a.c3d")
    [warning] = [str(w.message) for w in caught if "duplicate marker labels" in str(w.message)]
    assert warning == ("type-2a.c3d: 4 duplicate marker labels renamed (RANK->RANK_2, RKNE->RKNE_2, LANK->LANK_2, "
                       "LKNE->LKNE_2); RANK_2, RKNE_2, LANK_2, LKNE_2 have no samples and are left out, and posture "
                       "reads the first of each, which has its samples (RANK, RKNE, LKNE, LANK, 130 of 360 frames "
                       "each): nothing to do.")
    assert {"RANK", "RANK_2", "LKNE", "LKNE_2"} <= set(c.labels)
    assert c.missing_fraction == pytest.approx(0.697, abs=0.01)  # SOURCES.md: about 70 % missing


@pytest.mark.parametrize("first, beside", [
    ("empty", "LKNE has none"),     # the copy holds the samples: posture reads the empty one as LKNE
    ("5 cm away", "5.0 cm from LKNE"),
])
def test_a_duplicate_with_samples_beside_a_named_marker_says_how_to_have_it_read(tmp_path, first, beside):
    p = _smooth(10, 3)
    p[:, 0] = np.nan if first == "empty" else p[:, 1] + [0.0, 0.05, 0.0]
    path = write_trc(tmp_path / "dup.trc", _capture(p, ["LKNE", "Subject:LKNE", "probe"]))
    with pytest.warns(CaptureWarning) as caught:
        c = read_capture(path, up_axis="z")
    [warning] = [str(w.message) for w in caught if "duplicate marker labels" in str(w.message)]
    assert warning == (
        f"dup.trc: 1 duplicate marker labels renamed (LKNE->LKNE_2); copies with samples beside a marker posture reads "
        f"by its label: LKNE_2 10 of 10 frames, {beside}. Posture reads the first of each by the label and a copy only "
        "as an extra marker (on the segment it moves with): if a copy is the real marker, rename the labels apart in "
        "the capture software and export the file again (posture has no option to pick a copy).")
    assert c.labels == ("LKNE", "LKNE_2", "probe")
