"""Segment table of a subject: mass, length, COM and radii of gyration per segment.

Two sources, chosen by ``Subject.population``:

- ``"deleva"``: de Leva 1996 (``data/reference/deleva1996.csv``), sex-specific. Lengths are
  ``length_over_stature * stature``, masses ``mass_frac * body mass``, COM and radii of
  gyration as fractions of the segment length.
- ``"chinese"``: Shan & Bohn 2003 Chinese-adult regressions
  (``data/reference/shan_bohn2003_regressions.csv``) for masses and limb/head lengths;
  COM and radius-of-gyration fractions stay de Leva's (the stored Shan & Bohn moments of
  inertia carry an assumed unit and contain implausible entries, e.g. male foot and upper
  arm longitudinal moments of 555 and 1215 kg cm^2, so they are not used).

Trunk split: the de Leva three-part trunk maps onto the skeleton's three trunk bodies,
``pelvis`` = Lower trunk (OMPH-MIDH), ``lumbar`` = Middle trunk (XYPH-OMPH),
``thorax`` = Upper trunk (SUPR-XYPH). The head is de Leva's "Head 2" (VERT-CERV, head and
neck from C7 to the vertex), whose proximal end is the neck joint at C7. For the Chinese
table, thorax/abdomen/pelvis map to thorax/lumbar/pelvis; Shan & Bohn's pelvis length
reaches below the hip joint centres, so the three trunk lengths are rescaled together to
the de Leva trunk height (OMPH-MIDH + XYPH-OMPH + SUPR-XYPH) of the same stature.

``com_m`` is the distance of the COM from the segment's proximal end: the lower end for
pelvis, lumbar, thorax and head (the pelvis is measured up from the mid hip joint
centres), the upper joint for the limbs, the heel for the foot (de Leva's HEEL-TTIP).

Masses are renormalised to sum exactly to the body mass (de Leva's fractions sum to
1.000 within rounding; Shan & Bohn's regressions to within ~1 %); the factor applied is
kept in ``DataFrame.attrs["mass_renormalisation"]``.

Radii of gyration: ``rg_sagittal_m`` is about the sagittal (antero-posterior, x) axis,
``rg_transverse_m`` about the transverse (medio-lateral, y) axis, ``rg_longitudinal_m``
about the segment's long axis (z). De Leva's upper-trunk values (0.716 vs 0.454 of a short,
wide segment) only fit this reading.
"""
from __future__ import annotations

import pandas as pd

from .datafiles import read_reference
from .errors import SkeletonError
from .sides import split_side
from .types import Subject

#: segment names, in kinematic-tree order (the contract's index of segment_table)
SEGMENTS: tuple[str, ...] = (
    "pelvis", "lumbar", "thorax", "head",
    "upper_arm_l", "upper_arm_r", "forearm_l", "forearm_r", "hand_l", "hand_r",
    "thigh_l", "thigh_r", "shank_l", "shank_r", "foot_l", "foot_r",
)

#: the shoulder girdle's massless segments, beside SEGMENTS in a skeleton built with ``girdle=True``
#: (not rows of segment_table: their mass is in de Leva's upper trunk)
GIRDLE_SEGMENTS: tuple[str, ...] = ("scapula_l", "scapula_r")

#: table columns of segment_table
SEGMENT_COLUMNS: tuple[str, ...] = (
    "mass_kg", "length_m", "com_m", "rg_sagittal_m", "rg_transverse_m", "rg_longitudinal_m", "source",
)

#: de Leva row used for each segment (side stripped), and whether its first endpoint is the top
_DELEVA_ROW = {
    "pelvis": "Lower trunk", "lumbar": "Middle trunk", "thorax": "Upper trunk", "head": "Head 2",
    "upper_arm": "Upper arm", "forearm": "Forearm", "hand": "Hand",
    "thigh": "Thigh", "shank": "Shank", "foot": "Foot",
}
#: segments whose de Leva first endpoint is the distal (upper) end: COM measured from the other end
_MEASURED_FROM_SECOND = {"pelvis", "lumbar", "thorax", "head"}
_TRUNK = ("pelvis", "lumbar", "thorax")
#: Shan & Bohn segment name for each skeleton segment (side stripped)
_SHAN_BOHN_ROW = {"pelvis": "pelvis", "lumbar": "abdomen", "thorax": "thorax", "head": "head"}


def segment_kind(segment: str) -> str:
    """``thigh_l`` -> ``thigh``; an unsided segment (``pelvis``) -> itself."""
    return split_side(segment)[0]


def _deleva_rows(sex: str) -> pd.DataFrame:
    table = read_reference("deleva1996.csv")
    code = {"male": "M", "female": "F"}[sex]
    rows = table[table["sex"] == code].set_index("segment")
    missing = sorted(set(_DELEVA_ROW.values()) - set(rows.index))
    if missing:
        raise SkeletonError(
            f"deleva1996.csv: no {code} rows for {', '.join(missing)}. Restore the bundled table from the repository."
        )
    return rows


def _shan_bohn(subject: Subject, parameter: str) -> dict[str, float]:
    """Shan & Bohn regression value per segment kind (kg for mass, m for length)."""
    table = read_reference("shan_bohn2003_regressions.csv")
    group = f"{subject.sex} Chinese"
    rows = table[(table["group"] == group) & (table["parameter"] == parameter)].set_index("segment")
    if rows.empty:
        raise SkeletonError(
            f"shan_bohn2003_regressions.csv: no '{group}' {parameter} rows. Restore the bundled table."
        )
    y = rows["b0"] + rows["b1_per_kg"] * subject.mass_kg + rows["b2_per_cm"] * subject.stature_m * 100.0
    scale = 0.01 if parameter == "length" else 1.0  # lengths are regressed in cm
    return {name: float(v) * scale for name, v in y.items()}


def segment_table(subject: Subject) -> pd.DataFrame:
    """Mass, length, COM and radii of gyration of each segment of ``subject``.

    Parameters
    ----------
    subject : Subject
        Stature (m), mass (kg), sex and population ("deleva" or "chinese").

    Returns
    -------
    DataFrame indexed by segment (``SEGMENTS``) with columns ``mass_kg``, ``length_m``,
    ``com_m`` (COM distance from the proximal end, m), ``rg_sagittal_m``,
    ``rg_transverse_m``, ``rg_longitudinal_m`` (radii of gyration about the COM, m) and
    ``source``. Masses sum to ``subject.mass_kg``.

    Raises
    ------
    SkeletonError
        A bundled table is incomplete, or the Chinese regressions give a non-positive value
        for this body.
    """
    rows = _deleva_rows(subject.sex)
    h = subject.stature_m
    kinds = [segment_kind(s) for s in SEGMENTS]
    ref = rows.loc[[_DELEVA_ROW[k] for k in kinds]]
    length = pd.Series(ref["length_over_stature"].to_numpy() * h, index=SEGMENTS)
    mass = pd.Series(ref["mass_frac"].to_numpy() * subject.mass_kg, index=SEGMENTS)
    source = "de Leva 1996"
    if subject.population == "chinese":
        sb_mass = _shan_bohn(subject, "mass")
        sb_length = _shan_bohn(subject, "length")
        trunk_height = float(length[list(_TRUNK)].sum())
        for seg, kind in zip(SEGMENTS, kinds):
            name = _SHAN_BOHN_ROW.get(kind, kind)
            mass[seg], length[seg] = sb_mass[name], sb_length[name]
        bad = [s for s in SEGMENTS if not (mass[s] > 0 and length[s] > 0)]
        if bad:
            raise SkeletonError(
                f"{subject.name}: Shan & Bohn 2003 regressions give non-positive mass or length for "
                f"{', '.join(bad)} at stature {h:.2f} m, mass {subject.mass_kg:.1f} kg. "
                "Use population='deleva' for this body."
            )
        trunk = list(_TRUNK)
        length[trunk] *= trunk_height / float(length[trunk].sum())
        source = "Shan & Bohn 2003 (mass, length) + de Leva 1996 (COM, radii)"
    renorm = subject.mass_kg / float(mass.sum())
    mass *= renorm
    com_frac = ref["com_frac_from_first_endpoint"].to_numpy()
    from_second = [k in _MEASURED_FROM_SECOND for k in kinds]
    com_frac = [1.0 - f if second else f for f, second in zip(com_frac, from_second)]
    table = pd.DataFrame(
        {
            "mass_kg": mass,
            "length_m": length,
            "com_m": length * pd.Series(com_frac, index=SEGMENTS),
            "rg_sagittal_m": length * ref["rg_sagittal"].to_numpy(),
            "rg_transverse_m": length * ref["rg_transverse"].to_numpy(),
            "rg_longitudinal_m": length * ref["rg_longitudinal"].to_numpy(),
            "source": source,
        },
        index=pd.Index(SEGMENTS, name="segment"),
    )
    table.attrs["mass_renormalisation"] = renorm
    return table
