"""Subject: who was measured (stature, mass, sex)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from .errors import SkeletonError

Sex = Literal["female", "male"]

#: Plausible adult bodies; outside these the anthropometric regressions do not apply.
STATURE_RANGE_M = (1.20, 2.30)
MASS_RANGE_KG = (30.0, 250.0)


def check_body(stature_m: float, mass_kg: float, *, where: str = "subject") -> None:
    """Raise a clear SkeletonError for an impossible or implausible body."""
    lo, hi = STATURE_RANGE_M
    if not isinstance(stature_m, (int, float)) or not math.isfinite(stature_m) or not lo <= stature_m <= hi:
        hint = f" Stature is in metres; {stature_m / 100:.2f}?" if isinstance(stature_m, (int, float)) and math.isfinite(stature_m) and 120 <= stature_m <= 230 else ""
        raise SkeletonError(f"{where}: stature_m={stature_m} is outside {lo:.2f}-{hi:.2f} m.{hint}")
    lo, hi = MASS_RANGE_KG
    if not isinstance(mass_kg, (int, float)) or not math.isfinite(mass_kg) or not lo <= mass_kg <= hi:
        raise SkeletonError(f"{where}: mass_kg={mass_kg} is outside {lo:.0f}-{hi:.0f} kg. Mass is in kilograms.")


def check_sex(sex: str, *, where: str = "subject") -> Sex:
    s = str(sex).strip().lower()
    aliases = {"f": "female", "female": "female", "woman": "female", "m": "male", "male": "male", "man": "male"}
    if s not in aliases:
        raise SkeletonError(f"{where}: sex={sex!r} is not 'female' or 'male'. Pass --sex female or --sex male.")
    return aliases[s]  # type: ignore[return-value]


@dataclass(frozen=True)
class Subject:
    """A measured person. SI units: stature in m, mass in kg."""

    stature_m: float
    mass_kg: float
    sex: Sex
    name: str = "subject"
    #: segment-parameter table: "deleva" (de Leva 1996) or "chinese" (Shan & Bohn 2003)
    population: str = "deleva"

    def __post_init__(self) -> None:
        check_body(self.stature_m, self.mass_kg, where=self.name)
        object.__setattr__(self, "sex", check_sex(self.sex, where=self.name))
        if self.population not in ("deleva", "chinese"):
            raise SkeletonError(
                f"{self.name}: population={self.population!r} is unknown. Use 'deleva' or 'chinese'."
            )
        object.__setattr__(self, "stature_m", float(self.stature_m))
        object.__setattr__(self, "mass_kg", float(self.mass_kg))
