"""A batch's results as tidy Parquet tables, one per quantity, for pandas, DuckDB or Arrow.

``posture batch ... --parquet`` writes ``<out>/parquet/<table>.parquet`` for ``angles``, ``torques``,
``contacts``, ``coordinates`` and ``residuals``: one row per trial, frame and quantity, so hundreds
of trials are compared with one query instead of hundreds of folders read:

    trial (str), subject (str), frame (int32), time_s (float64), seated (bool, null when unknown),
    quantity (str, with its unit: ``knee_l_deg``, ``torque_knee_angle_l_nm``, ``pelvis_tx_m``),
    unit (str: ``deg``, ``N.m``, ``N`` or ``m``, the quantity's suffix spelt out), value (float64)

The per-trial CSV files stay the reference (docs/results.md); these tables are read from them
through ``posture.results.read_results``, one trial at a time (one row group each), so a batch of
any size is written in bounded memory. Each file is written atomically.
"""
from __future__ import annotations

import os
from itertools import chain
from pathlib import Path
from typing import Iterable, Iterator

import numpy as np
import pandas as pd

from skeletons.osim import PELVIS_TRANSLATIONS

from .atomic import atomic_path
from .results import find_results, read_results

__all__ = ["TABLES", "COLUMNS", "PARQUET_FOLDER", "UNIT_OF_SUFFIX", "tidy_table", "unit_of", "write_batch_parquet",
           "write_summary_parquet"]

#: the tables written, each from the ``TrialResult`` field of the same name
TABLES = ("angles", "torques", "contacts", "coordinates", "residuals")
#: columns of every table, in order
COLUMNS = ("trial", "subject", "frame", "time_s", "seated", "quantity", "unit", "value")
#: the unit of a quantity, from the suffix of its name (``knee_l_deg``, ``torque_hip_flexion_r_nm``, ``seat_fz_n``)
UNIT_OF_SUFFIX = {"deg": "deg", "nm": "N.m", "n": "N", "m": "m"}
#: folder of the batch's results holding the tables
PARQUET_FOLDER = "parquet"
#: coordinates.mot has no units in its names: translations are m, the rest degrees (docs/CONTRACTS.md)
_METRES = {name for name, _ in PELVIS_TRANSLATIONS}


def _schema():
    import pyarrow as pa

    return pa.schema([("trial", pa.string()), ("subject", pa.string()), ("frame", pa.int32()),
                      ("time_s", pa.float64()), ("seated", pa.bool_()), ("quantity", pa.string()),
                      ("unit", pa.string()), ("value", pa.float64())])


def unit_of(quantity: str) -> str:
    """The unit of a tidy table's quantity, from its name's suffix; a name without a known suffix is a bug."""
    suffix = quantity.rsplit("_", 1)[-1]
    if suffix not in UNIT_OF_SUFFIX:
        raise ValueError(f"quantity {quantity!r} has no unit suffix ({', '.join(UNIT_OF_SUFFIX)})")
    return UNIT_OF_SUFFIX[suffix]


def _with_units(table: str, wide: pd.DataFrame) -> pd.DataFrame:
    """The wide table with ``time_s`` first and a unit at the end of every quantity's name."""
    if table != "coordinates":
        return wide
    named = {c: f"{c}_m" if c in _METRES else f"{c}_deg" for c in wide.columns if c != "time"}
    return wide.rename(columns={"time": "time_s", **named})


def tidy_table(table: str, wide: pd.DataFrame, *, trial: str, subject: str,
               seated: np.ndarray | None = None) -> pd.DataFrame:
    """One trial's wide table (``time_s`` + one column per quantity) as tidy rows (``COLUMNS``).

    ``seated`` (T,) bool marks the seated frames (angles.csv's ``seated`` column); None: unknown.
    """
    wide = _with_units(table, wide)
    quantities = [c for c in wide.columns if c not in ("time_s", "seated")]
    n = len(wide)
    values = wide[quantities].to_numpy(dtype=float)  # (T, Q)
    if seated is None and "seated" in wide:
        seated = wide["seated"].to_numpy() != 0
    flags = pd.array(np.repeat(seated, len(quantities)) if seated is not None and len(seated) == n
                     else [pd.NA] * (n * len(quantities)), dtype="boolean")
    return pd.DataFrame({
        "trial": trial, "subject": subject,
        "frame": np.repeat(np.arange(n, dtype=np.int32), len(quantities)),
        "time_s": np.repeat(wide["time_s"].to_numpy(dtype=float), len(quantities)),
        "seated": flags, "quantity": np.tile(np.array(quantities, dtype=object), n),
        "unit": np.tile(np.array([unit_of(q) for q in quantities], dtype=object), n),
        "value": values.ravel(),
    }, columns=list(COLUMNS))


def _trial_rows(table: str, trials: list) -> Iterator[pd.DataFrame]:
    """The tidy rows of ``table``, one trial at a time (trials without the table are passed over)."""
    for t in trials:
        wide = t.angles if table == "angles" else getattr(read_results(t.folder, fields=(table,)), table)
        if wide is None or not len(wide):
            continue
        seated = t.angles["seated"].to_numpy() != 0 if t.angles is not None and "seated" in t.angles else None
        subject = str(((t.summary or {}).get("subject") or {}).get("name") or "")
        yield tidy_table(table, wide, trial=t.name, subject=subject, seated=seated)


def write_batch_parquet(folders: str | os.PathLike | Iterable[str | os.PathLike], out_dir: str | os.PathLike
                        ) -> dict[str, Path]:
    """Write the tidy tables of every finished trial folder in ``folders`` to ``out_dir/parquet/``.

    ``folders``: trial folders, or one folder: a trial's, or a batch's (its trials: ``posture.results.find_results``),
    not the characters of its name.
    Returns ``{table: path}`` of the files written (a table no trial has is not written).
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    if isinstance(folders, (str, os.PathLike)):
        folders = find_results(folders)
    schema = _schema()
    trials = [t for t in (read_results(f, fields=("summary", "angles")) for f in folders) if t.finished]
    written: dict[str, Path] = {}
    for table in TABLES:
        parts = _trial_rows(table, trials)
        first = next(parts, None)
        if first is None:
            continue
        path = Path(out_dir) / PARQUET_FOLDER / f"{table}.parquet"
        with atomic_path(path) as tmp:
            writer = pq.ParquetWriter(tmp, schema, compression="zstd")
            try:
                for rows in chain([first], parts):  # one row group per trial
                    writer.write_table(pa.Table.from_pandas(rows, schema=schema, preserve_index=False))
            finally:
                writer.close()
        written[table] = path
    return written


def write_summary_parquet(table: pd.DataFrame, out_dir: str | os.PathLike) -> dict[str, Path]:
    """``write_batch_parquet`` of a batch's summary table (``posture.batch.run_batch``, batch_summary.csv): the
    folders of its trials that are finished (``run`` done or kept) and not failed."""
    usable = table[table["run"].isin(("done", "kept")) & (table["status"] != "failed")]
    return write_batch_parquet(usable["folder"], out_dir)
