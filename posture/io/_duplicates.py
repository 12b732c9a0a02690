"""Duplicate marker labels: renamed apart (``LKNE``, ``LKNE_2``), and the warning saying which copy holds the samples.

A file may carry one label twice (Motion Analysis / Helen Hayes exports such as c3d.org's ``type-2a.c3d``, whose
second ``LKNE`` is empty). The reader keeps the first copy under the label, so the marker set reads it by its name
(``LKNE``, the lateral femoral epicondyle), and suffixes the others (``LKNE_2``), which no marker set names (but
where the suffixed label is a marker's: BTK's ``Gait.c3d``'s second ``RFOO``, ``RFOO_2``, reads as ``RFOO2``): the
fit takes a suffixed copy with samples only as an extra marker, registered on the segment it moves with. Posture
has no option to choose the copy; the labels are renamed apart in the capture software.
"""
from __future__ import annotations

import numpy as np

from skeletons.markers import strip_prefix

__all__ = ["rename_duplicates", "duplicates_warning"]

#: names listed in a warning before '...'
LISTED = 6


def rename_duplicates(labels: list[str]) -> tuple[list[str], list[str], list[list[int]]]:
    """Labels with ``Subject:`` prefixes stripped and duplicates renamed ``LASI_2``.

    Returns the labels, the renamings (``"LASI->LASI_2"``) and the groups of columns that shared a label, the
    column keeping the label first.
    """
    seen: dict[str, int] = {}
    out, renamed = [], []
    columns: dict[str, list[int]] = {}
    for i, raw in enumerate(labels):
        name = strip_prefix(raw) or f"unnamed_{i + 1}"
        columns.setdefault(name, []).append(i)
        if name in seen:
            seen[name] += 1
            new = f"{name}_{seen[name]}"
            while new in seen:
                seen[name] += 1
                new = f"{name}_{seen[name]}"
            renamed.append(f"{name}->{new}")
            name = new
        seen.setdefault(name, 1)
        out.append(name)
    return out, renamed, [cols for cols in columns.values() if len(cols) > 1]


def _listed(names: list[str]) -> str:
    return ", ".join(names[:LISTED]) + (", ..." if len(names) > LISTED else "")


def _apart_cm(positions: np.ndarray, a: int, b: int) -> float:
    """Median distance between two markers over the frames where both have a sample, cm (NaN: no such frame)."""
    d = np.linalg.norm(positions[:, a] - positions[:, b], axis=1)
    d = d[np.isfinite(d)]
    return float(np.median(d)) * 100.0 if d.size else float("nan")


def duplicates_warning(where: str, renamed: list[str], groups: list[list[int]], suffixed: list[str],
                       labels: list[str], positions: np.ndarray, known: set[str]) -> str:
    """The one-line warning of ``rename_duplicates``' renamings: which copies hold samples, how many, which copy
    posture reads by the label, and what to do.

    Parameters
    ----------
    where : the file's name.
    renamed, groups, suffixed : ``rename_duplicates``' renamings, groups and labels.
    labels : the final labels (canonical names where the marker set matched, e.g. ``r asis`` -> ``RASI``).
    positions : (T, M, 3) markers, NaN where missing, m.
    known : the marker registry's names: a label among them is read by its name.
    """
    n_frames = positions.shape[0]
    samples = (~np.isnan(positions).any(axis=2)).sum(axis=0)

    def copy(i: int) -> str:
        return suffixed[i] if labels[i] == suffixed[i] else f"{suffixed[i]} (read as {labels[i]})"

    contested, unknown, empty, kept = [], [], [], []  # (column, text), sorted by column below
    for first, *copies in groups:
        full = [i for i in copies if samples[i]]
        empty += [(i, suffixed[i]) for i in copies if not samples[i]]
        if samples[first] and not full:
            kept.append((first, first))
        for i in full:
            if labels[first] not in known:
                unknown.append((i, copy(i)))
                continue
            apart = _apart_cm(positions, first, i)
            beside = (f"{labels[first]} {'has none' if not samples[first] else 'never at the same time'}"
                      if not np.isfinite(apart) else f"at {labels[first]}'s positions" if apart < 0.05 else
                      f"{apart:.1f} cm from {labels[first]}")
            contested.append((i, f"{copy(i)} {samples[i]} of {n_frames} frames, {beside}"))
    reread = [f"{suffixed[i]} as {labels[i]}" for i, _ in sorted(contested) if labels[i] != suffixed[i]]
    contested, unknown, empty, kept = ([text for _, text in sorted(x)] for x in (contested, unknown, empty, kept))
    said = []
    if contested:
        more = f"; and {len(contested) - 4} more" if len(contested) > 4 else ""
        said.append(f"copies with samples beside a marker posture reads by its label: {'; '.join(contested[:4])}{more}")
    if unknown:
        one = len(unknown) == 1
        fitted = "it is fitted as an extra marker like its" if one else "they are fitted as extra markers like their"
        said.append(f"{_listed(unknown)} {'copies a label' if one else 'copy labels'} no marker set names, so {fitted} "
                    "first")
    if empty:
        counts = {int(samples[i]) for i in kept}
        each = " each" if len(kept) > 1 else ""
        have = (f"{_listed([labels[i] for i in kept])}, {counts.pop()} of {n_frames} frames{each}" if len(counts) == 1
                else f"{_listed([f'{labels[i]} {samples[i]}' for i in kept])} of {n_frames} frames")
        first = f", and posture reads the first of each, which has its samples ({have})" if kept else ""
        said.append(f"{_listed(empty)} {'have' if len(empty) > 1 else 'has'} no samples and "
                    f"{'are' if len(empty) > 1 else 'is'} left out{first}")
    other = f", or as the marker its new label names ({_listed(reread)})" if reread else ""
    end = (". Posture reads the first of each by the label and a copy only as an extra marker (on the segment it moves "
           f"with){other}: if a copy is the real marker, rename the labels apart in the capture software and export "
           "the file again (posture has no option to pick a copy)." if contested else ": nothing to do.")
    return f"{where}: {len(renamed)} duplicate marker labels renamed ({_listed(renamed)}); {'; '.join(said)}{end}"
