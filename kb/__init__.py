"""Knowledge base of seated postures over stature and mass.

- ``kb.open(path)`` -> ``KnowledgeBase``; ``.query(stature_m=, mass_kg=, sex=)`` -> ``KnowledgeBasePrediction``
  (vectorised: one call for a population).
- ``kb.build(results, out)`` -> ``BuildReport``: a results folder, or a list of them, into SQLite
  (``kb.schema``), one task, quality-gated; ``kb.build_per_task`` one knowledge base per task.
- ``kb.validate(kb)``: nested leave-one-subject-out error and 90 % interval coverage per quantity.
- ``kb.accommodation(kb, bodies)``: expected share of a population inside each comfort range;
  ``kb.read_anthropometry(path)`` reads ANSUR II (the default) or a stature/mass table.
- ``validate`` and ``accommodation`` take an opened ``KnowledgeBase`` or the path of its file.

The names are imported on first use, so ``posture kb --help`` starts without the fitting code.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from skeletons.lazy import lazy_exports

#: public name -> module it lives in
_EXPORTS: dict[str, str] = {
    "BuildReport": ".builder", "build": ".builder", "build_per_task": ".builder", "accommodation": ".population", "read_anthropometry": ".population",
    "KnowledgeBase": ".query", "KnowledgeBasePrediction": ".query", "open": ".query", "SCHEMA_VERSION": ".schema",
    "validate": ".validation",
}
__all__ = ["BuildReport", "KnowledgeBase", "KnowledgeBasePrediction", "SCHEMA_VERSION", "accommodation", "build",
           "build_per_task", "open",
           "read_anthropometry", "validate"]

if TYPE_CHECKING:  # for editors and type checkers; at run time the names are lazy
    from .builder import BuildReport, build, build_per_task
    from .population import accommodation, read_anthropometry
    from .query import KnowledgeBase, KnowledgeBasePrediction, open  # noqa: A004 - kb.open(path) is the contract's name
    from .schema import SCHEMA_VERSION
    from .validation import validate


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, namespace=globals())
