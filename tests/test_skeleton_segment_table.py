"""segment_table: de Leva 1996 and Shan & Bohn 2003 segment parameters scaled to the subject."""
from __future__ import annotations

import numpy as np
import pytest

from skeletons.anthropometry import SEGMENT_COLUMNS, SEGMENTS, segment_table
from skeletons.types import Subject


@pytest.mark.parametrize("population", ["deleva", "chinese"])
@pytest.mark.parametrize("sex", ["female", "male"])
def test_masses_sum_to_body_mass(sex: str, population: str) -> None:
    table = segment_table(Subject(1.70, 68.0, sex, population=population))
    assert tuple(table.index) == SEGMENTS
    assert tuple(table.columns) == SEGMENT_COLUMNS
    assert table["mass_kg"].sum() == pytest.approx(68.0, abs=1e-9)
    assert (table[["mass_kg", "length_m", "com_m", "rg_sagittal_m"]] > 0).all().all()
    assert (table["com_m"] < table["length_m"]).all()


def test_deleva_male_values_scale_with_stature_and_mass() -> None:
    table = segment_table(Subject(1.80, 80.0, "male"))
    # de Leva 1996 male: thigh 0.2425 H, 14.16 % body mass, COM 40.95 % from the hip
    assert table.loc["thigh_l", "length_m"] == pytest.approx(0.2425 * 1.80, rel=1e-9)
    assert table.loc["thigh_l", "mass_kg"] == pytest.approx(0.1416 * 80.0, rel=1e-3)
    assert table.loc["thigh_l", "com_m"] == pytest.approx(0.4095 * 0.2425 * 1.80, rel=1e-9)
    # head 2 (VERT-CERV): COM measured up from C7
    assert table.loc["head", "com_m"] == pytest.approx((1 - 0.5002) * 0.1395 * 1.80, rel=1e-9)
    taller = segment_table(Subject(1.90, 80.0, "male"))
    np.testing.assert_allclose(taller["length_m"] / table["length_m"], 1.90 / 1.80)
    assert table.loc["upper_arm_l", "mass_kg"] == table.loc["upper_arm_r", "mass_kg"]


def test_chinese_uses_shan_bohn_masses_and_de_leva_trunk_height() -> None:
    subject = Subject(1.72, 65.0, "male", population="chinese")
    table = segment_table(subject)
    # Shan & Bohn 2003 male Chinese thigh: 4.0 + 0.156*65 - 0.036*172 = 7.948 kg (before renormalisation)
    renorm = table.attrs["mass_renormalisation"]
    assert table.loc["thigh_l", "mass_kg"] == pytest.approx(7.948 * renorm, rel=1e-6)
    assert abs(renorm - 1.0) < 0.01
    deleva = segment_table(Subject(1.72, 65.0, "male"))
    trunk = ["pelvis", "lumbar", "thorax"]
    assert table.loc[trunk, "length_m"].sum() == pytest.approx(deleva.loc[trunk, "length_m"].sum())
    assert table["source"].iloc[0].startswith("Shan & Bohn 2003")
