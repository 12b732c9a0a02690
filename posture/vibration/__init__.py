"""Whole-body vibration: lumped seated-human models and ISO 2631-1 evaluation.

- ``LumpedModel``, ``Link``: masses and Kelvin-Voigt links as data; transmissibility (an array, or
  ``transmissibility_table``: one labelled column per mass), apparent mass, resonances (``Resonance``
  named tuples), time response (``model.py``).
- ``FiveDOF``: the project's 5-DOF seated model (topology, the study's bounds, masses from the
  subject's segments, per-kg default k and c: ``fivedof.py``; derivation in docs/vibration_model.md).
- ``biodynamics``: the measured references (ISO 5982 mean STHT, Fairley & Griffin's apparent mass
  and magnitude law) and the agreement measure (``biodynamics.py``).
- ``calibration``: how the default k and c were identified on them (``calibration.py``).
- ``at_magnitude``: the body at an r.m.s. seat magnitude, softened as people soften (``magnitude.py``).
- ``identify``: bounded least-squares fit of k and c to measured transmissibility, with what the
  outputs determine (``identify.py``).
- ``iso2631``: weightings Wk Wd Wf Wc We Wj, weighted r.m.s., MTVV, VDV, crest factor,
  vibration total value, A(8), comfort label, the band a signal needs (``iso2631.py``).
- ``trial_indices``: the "vibration" block of a trial's summary.json (``indices.py``).
"""
from __future__ import annotations

from . import biodynamics as biodynamics
from . import iso2631 as iso2631
from .fivedof import FiveDOF as FiveDOF
from .identify import Identification as Identification
from .identify import identify as identify
from .indices import trial_indices as trial_indices
from .magnitude import at_magnitude as at_magnitude
from .model import Link as Link
from .model import LumpedModel as LumpedModel
from .model import Resonance as Resonance

__all__ = ["FiveDOF", "Identification", "LumpedModel", "Link", "Resonance", "at_magnitude", "biodynamics", "identify",
           "iso2631", "trial_indices"]
