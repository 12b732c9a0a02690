"""Write then read gives the same capture back: TRC to 1e-9 m, C3D to float32 precision."""
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from _paths import MOCAP, STS1
from posture.io import read_capture, write_c3d, write_trc
from posture.types import Capture


@st.composite
def captures(draw):
    """Random captures: 1-40 frames, 1-12 markers, +-2 m, NaN gaps, any rate."""
    seed = draw(st.integers(0, 2**32 - 1))
    n_frames, n_markers = draw(st.integers(1, 40)), draw(st.integers(1, 12))
    rng = np.random.default_rng(seed)
    p = rng.uniform(-2.0, 2.0, size=(n_frames, n_markers, 3))
    p[rng.random((n_frames, n_markers)) < draw(st.floats(0.0, 0.5))] = np.nan
    rate = draw(st.sampled_from([50.0, 60.0, 100.0, 120.0, 69.9, 1000.0]))
    return Capture(labels=tuple(f"M{j}" for j in range(n_markers)), positions_m=p, rate_hz=rate,
                   first_frame=draw(st.integers(0, 500)))


SETTINGS = settings(max_examples=25, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])


def _assert_same(back, c, atol):
    assert back.labels == c.labels
    assert back.rate_hz == pytest.approx(c.rate_hz, rel=1e-6)
    assert back.n_frames == c.n_frames and back.first_frame == c.first_frame
    # the clock too (Frame# and Time of a TRC, a C3D's first frame), to the rate's precision (C3D: float32)
    np.testing.assert_allclose(back.time_s, c.time_s, rtol=1e-6, atol=0)
    np.testing.assert_array_equal(back.missing, c.missing)
    np.testing.assert_allclose(back.positions_m, c.positions_m, atol=atol, equal_nan=True)


@SETTINGS
@given(c=captures())
def test_trc_round_trip(tmp_path, c):
    path = write_trc(tmp_path / "rt.trc", c)
    _assert_same(read_capture(path, up_axis="z"), c, atol=1e-9)


@pytest.mark.slow
@SETTINGS
@given(c=captures())
def test_c3d_round_trip(tmp_path, c):
    path = write_c3d(tmp_path / "rt.c3d", c)
    # float32 in mm: 2000 mm has a 1.2e-4 mm step
    _assert_same(read_capture(path, up_axis="z"), c, atol=2e-7)


def test_real_capture_round_trips_through_both_formats(tmp_path):
    """STS1 (project frame after reading) -> TRC and C3D -> the same markers, axes detected again."""
    c = read_capture(STS1)
    for writer, suffix, atol in ((write_trc, "trc", 1e-9), (write_c3d, "c3d", 1e-6)):
        back = read_capture(writer(tmp_path / f"sts1.{suffix}", c))
        assert back.metadata["axis_conversion"] == "x=+x_file, y=+y_file, z=+z_file"  # found z-up from the body
        _assert_same(back, c, atol)
        assert back.metadata["markerset"] == "pig"  # canonical names written: they match Plug-in Gait


def test_trc_in_opensim_axes_is_y_up_and_reads_back(tmp_path):
    c = read_capture(STS1)
    path = write_trc(tmp_path / "osim.trc", c, opensim_axes=True)
    back = read_capture(path)
    assert back.metadata["up_axis"] == "+y" and back.metadata["axis_conversion"] == "x=+x_file, y=-z_file, z=+y_file"
    _assert_same(back, c, 1e-9)
    original = STS1.read_text().splitlines()[6].split("\t")[2:5]   # AddBiomechanics writes OpenSim axes too
    written = path.read_text().splitlines()[6].split("\t")[2:5]
    np.testing.assert_allclose([float(v) for v in written], [1000 * float(v) for v in original], atol=1e-6)


def test_written_trc_opens_in_opensim(tmp_path):
    """OpenSim's own TRC reader takes the file (it rejects empty trailing cells: NaN is written)."""
    osim = pytest.importorskip("opensim")
    c = read_capture(MOCAP / "BTKData/Input/TRCSamples/Gait.trc")  # 45 % missing
    table = osim.TimeSeriesTableVec3(str(write_trc(tmp_path / "gait.trc", c, opensim_axes=True)))
    assert (table.getNumRows(), table.getNumColumns()) == (c.n_frames, c.n_markers)
    assert list(table.getColumnLabels()) == list(c.labels)
    row = table.getRowAtIndex(200)
    for j in range(c.n_markers):
        x, y, z = (row[j].get(k) for k in range(3))
        expected = c.positions_m[200, j] * 1000
        np.testing.assert_allclose([x, z, y], [expected[0], -expected[1], expected[2]], atol=1e-6)
