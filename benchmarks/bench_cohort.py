"""A small synthetic driver cohort shared by the IK, batch, memory and viewer rows."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from posture.package import bundled_package
from posture.synth import synth_cohort
from skeletons.types import Subject


@dataclass(frozen=True)
class Cohort:
    folder: Path
    manifest: Path
    table: pd.DataFrame

    def first_trial(self) -> tuple[Subject, Path]:
        return self.trials()[0]

    def trials(self) -> list[tuple[Subject, Path]]:
        return [(Subject(float(r.stature_m), float(r.mass_kg), r.sex, name=r.subject), self.folder / r.capture)
                for r in self.table.itertuples(index=False)]


def make(folder: Path, n: int = 10, duration_s: float = 6.0) -> Cohort:
    table = synth_cohort(n, bundled_package("sedan"), folder, seed=7, duration_s=duration_s)
    return Cohort(folder, folder / "manifest.csv", table)
