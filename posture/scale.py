"""Personalise a skeleton from a static trial, as OpenSim's Scale tool does.

1. Segment scale factors: one factor per segment kind (left and right share it), bounded to
   ``skeletons.build.SCALE_RANGE`` of the anthropometric lengths, found by bounded least
   squares (scipy ``least_squares``) on the landmark-marker residuals of the static pose, the
   pose being refitted for every trial value of the factors.
2. Marker offsets: with the scaled skeleton fitted to the static frames, every marker
   (landmarks and cluster markers alike) is placed at its median position in its segment
   frame, so the motion trials reuse the static trial's marker placement.

The result is a new Skeleton; ``save_personalisation`` / ``load_personalisation`` keep the
factors and offsets of one subject as JSON. ``skeleton_for`` is the one path from a subject (and
its static trial) to the skeleton every command fits: process, batch, gap, export, benchmarks.
"""
from __future__ import annotations

import json
import os
import warnings
import weakref
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from skeletons.anthropometry import GIRDLE_SEGMENTS, SEGMENTS, segment_kind, segment_table
from skeletons.build import SCALE_RANGE, build_from_tables, build_skeleton
from skeletons.landmarks import read_landmarks
from skeletons.errors import CaptureError, FitError, SkeletonError
from skeletons.skeleton import Skeleton
from skeletons.types import Subject

from .atomic import write_json
from .hashing import file_sha256
from .fit import registry_segments, segment_joints, skeleton_placements, fit_frames, marker_set, register_markers
from .types import Capture

__all__ = ["skeleton_for", "personalise", "personalise_cached", "personalisation_cache", "save_personalisation",
           "load_personalisation", "static_trial", "check_subject", "SCALE_KINDS"]

#: segment kinds scaled together (left and right share one factor)
SCALE_KINDS = ("pelvis", "lumbar", "thorax", "head", "upper_arm", "forearm", "hand", "thigh", "shank", "foot")
#: static frames used for the marker offsets
STATIC_FRAMES = 10
SCHEMA = 1
#: residual evaluations of the scale fit (each refits the static pose)
MAX_NFEV = 12


def _scale_dict(factors: np.ndarray) -> dict[str, float]:
    by_kind = dict(zip(SCALE_KINDS, (float(f) for f in factors)))
    return {seg: by_kind[segment_kind(seg)] for seg in SEGMENTS}


def _static_frames(capture: Capture, n: int) -> np.ndarray:
    present = (~capture.missing).sum(axis=1)
    good = np.flatnonzero(present >= present.max() - 1)
    return good[np.linspace(0, len(good) - 1, min(n, len(good))).astype(int)]


def personalise(skeleton: Skeleton, static_capture: Capture, *, fit_scale: bool = True,
                girdle: bool | None = None) -> Skeleton:
    """A new Skeleton with segment scale factors and marker offsets fitted to a static trial.

    Parameters
    ----------
    skeleton : Skeleton
        The subject's anthropometric skeleton (``build_skeleton(subject)``).
    static_capture : Capture
        A static (standing or seated) trial of the same subject, markers labelled as in the
        motion trials.
    fit_scale : bool
        Fit segment scale factors (else only marker offsets).
    girdle : bool or None
        Give the skeleton the shoulder girdle (``skeletons.build.GIRDLE_GROUP``); None (default): when
        ``skeleton`` has it or the static trial has scapula markers (``needs_girdle``).

    Returns
    -------
    Skeleton
        ``skeleton.scale`` holds the factors; every marker of the static trial that sits
        rigidly on a segment is a marker frame at its static position.

    Raises
    ------
    FitError
        The static trial has fewer than 3 of the skeleton's markers.
    """
    where = str(static_capture.source) if static_capture.source else "static capture"
    subject = skeleton.subject
    has = ~static_capture.missing.all(axis=0)
    known = [l for l, ok in zip(static_capture.labels, has) if ok and l in skeleton.marker_frames]
    if len(known) < 3:
        raise FitError(
            f"{where}: only {len(known)} markers of the static trial are on skeleton '{skeleton.name}'. "
            "Check the static trial's labels (posture inspect)."
        )
    frames = _static_frames(static_capture, STATIC_FRAMES)
    idx = {l: i for i, l in enumerate(static_capture.labels)}
    X = static_capture.positions_m[frames][:, [idx[l] for l in known]]
    with warnings.catch_warnings():  # a marker absent from every chosen frame stays NaN (weight 0)
        warnings.simplefilter("ignore", RuntimeWarning)
        mean_frame = np.nanmean(X, axis=0)[None]
    factors = np.ones(len(SCALE_KINDS))
    if fit_scale:
        factors = _fit_scale(skeleton, known, mean_frame)
    labels = [l for l, ok in zip(static_capture.labels, has) if ok]
    girdle = (skeleton.has_girdle or needs_girdle(labels)) if girdle is None else bool(girdle)
    scaled = build_skeleton(subject, scale=_scale_dict(factors))
    ms = marker_set(scaled, skeleton_placements(scaled, known))
    q, _, _, _ = fit_frames(scaled, ms, X, max_iter=30)
    if girdle:  # the static posture defines the scapulae's reference: the girdle at zero, as the thorax
        with_girdle = build_skeleton(subject, scale=_scale_dict(factors), girdle=True)
        q, scaled = _girdle_at_zero(q, scaled, with_girdle), with_girdle
    Xall = static_capture.positions_m[frames][:, [idx[l] for l in labels]]
    segments = dict(registry_segments(labels, scaled.segment_names))
    segments.update({l: scaled.marker_segments[l] for l in labels if l in scaled.marker_segments})
    # a marker far from a landmarked segment's bone is left out here, and named when the motion is fitted
    placed = register_markers(scaled, q, Xall, labels, segments,
                              landmarked={scaled.marker_segments[l] for l in known})
    offsets = {label: (seg, off) for label, (seg, off, _) in placed.items()}
    return build_skeleton(subject, scale=_scale_dict(factors), marker_offsets=offsets, girdle=girdle)


def _girdle_at_zero(q: np.ndarray, skeleton: Skeleton, girdle: Skeleton) -> np.ndarray:
    """(F, nq) of ``skeleton`` -> the same postures on ``girdle`` (its girdle twin), the girdle's coordinates at 0."""
    src, dst = skeleton.model, girdle.model
    out = np.zeros((len(q), dst.nq))
    out[:, :7] = q[:, :7]
    for jid in range(2, dst.njoints):
        name = dst.names[jid]
        if src.existJointName(name):
            out[:, dst.joints[jid].idx_q] = q[:, src.joints[src.getJointId(name)].idx_q]
    return out


def needs_girdle(labels) -> bool:
    """Whether a capture's markers sit on the scapulae (the registry's ``scapula`` clusters, e.g. Kinetics
    Toolkit's ScapulaL1-3): then the skeleton needs the shoulder girdle to follow them. A capture whose
    acromion markers move against its thorax's needs it too (``acromion_moves``, from the positions)."""
    return any(seg in GIRDLE_SEGMENTS for seg in registry_segments(labels, SEGMENTS + GIRDLE_SEGMENTS).values())


#: an acromion marker moves with the scapula, not the thorax, when its distances to the thorax's own
#: markers spread (5th to 95th percentile) by more than this, median over the pairs, m. Over the bundled
#: captures: the tennis serve 6.1 cm (arms overhead); every other capture 2.4 cm or less (walking,
#: sit-to-stand, statics: 0.1-2.4 cm), skin motion included
ACROMION_SPREAD_M = 0.04


def acromion_moves(labels, positions_m: np.ndarray) -> bool:
    """Whether the capture's acromion markers (``LSHO``, ``RSHO`` or their aliases) move against its
    thorax markers (C7, CLAV, STRN, T10...) by more than ``ACROMION_SPREAD_M``: a shoulder girdle that the
    skeleton without one would have to follow by twisting the trunk."""
    from skeletons import markers as registry

    labels = list(labels)
    segments = registry_segments(labels)
    thorax = [i for i, l in enumerate(labels) if segments.get(l) == "thorax"]
    acromion = [i for i, l in enumerate(labels) if registry.canonical_name(l) in ("LSHO", "RSHO")]
    spreads = []
    for a in acromion:
        for t in thorax:
            d = np.linalg.norm(positions_m[:, a] - positions_m[:, t], axis=1)
            d = d[np.isfinite(d)]
            if d.size >= 10:
                spreads.append(float(np.percentile(d, 95) - np.percentile(d, 5)))
    return bool(spreads) and float(np.median(spreads)) > ACROMION_SPREAD_M


def _fit_scale(skeleton: Skeleton, known: list[str], target: np.ndarray) -> np.ndarray:
    """Scale factors per SCALE_KINDS minimising the static landmark residuals.

    Only kinds that move one of the static trial's markers (the marker's segment and every
    segment between it and the pelvis) are fitted; a head or hand without markers keeps 1.
    """
    subject, landmarks = skeleton.subject, read_landmarks()
    table = segment_table(subject)  # unscaled: the factors are relative to the anthropometry
    model, seg_joint = skeleton.model, segment_joints(skeleton)
    seen = set()
    for label in known:
        support = set(model.supports[int(model.frames[skeleton.marker_frames[label]].parentJoint)])
        seen |= {segment_kind(seg) for seg, jid in seg_joint.items() if jid in support}
    free = np.array([k in seen for k in SCALE_KINDS])
    state = {"q": None, "held": None}

    def residuals(x: np.ndarray) -> np.ndarray:
        factors = np.ones(len(SCALE_KINDS))
        factors[free] = x
        sk = build_from_tables(subject, table, landmarks, scale=_scale_dict(factors))
        ms = marker_set(sk, skeleton_placements(sk, known))
        q, r, _, held = fit_frames(sk, ms, target, max_iter=40, q_start=state["q"], held=state["held"])
        if state["q"] is None:  # later evaluations start from the first pose, same held coordinates
            state["q"], state["held"] = q[0], held
        return np.nan_to_num(r[0], nan=0.0)

    lo, hi = SCALE_RANGE
    result = least_squares(residuals, np.ones(int(free.sum())), bounds=(lo, hi), diff_step=1e-3, max_nfev=MAX_NFEV)
    factors = np.ones(len(SCALE_KINDS))
    factors[free] = result.x
    return factors


def marker_offsets(skeleton: Skeleton) -> dict[str, tuple[str, np.ndarray]]:
    """Where each marker sits on ``skeleton``: marker -> (segment, (3,) position in the segment frame, m)."""
    model = skeleton.model
    return {name: (skeleton.marker_segments[name], np.array(model.frames[fid].placement.translation, float))
            for name, fid in skeleton.marker_frames.items()}


def rebuilt(skeleton: Skeleton, *, offsets: dict[str, tuple[str, np.ndarray]] | None = None,
            centres: dict[str, np.ndarray] | None = None, tables: tuple | None = None) -> Skeleton:
    """``skeleton`` built again from the tables with its scale, girdle, marker offsets and located joint
    centres, ``offsets`` and ``centres`` replacing some of them. Calibrated segment masses
    (``posture.inertia.apply_inertia``) are not kept: apply them to the result. ``tables``: the
    subject's segment table and the landmark table, already read (a loop that rebuilds)."""
    table, landmarks = tables or (segment_table(skeleton.subject), read_landmarks())
    return build_from_tables(skeleton.subject, table, landmarks, scale=dict(skeleton.scale) or None,
                             marker_offsets={**marker_offsets(skeleton), **(offsets or {})}, girdle=skeleton.has_girdle,
                             joint_centres={**skeleton.located_centres, **(centres or {})} or None)


def with_markers(skeleton: Skeleton, offsets: dict[str, tuple[str, np.ndarray]]) -> Skeleton:
    """``skeleton`` with markers placed at ``offsets`` (the others where they were): the model a fit
    that registered its markers on the motion (``Motion.marker_offsets``) was fitted with."""
    return rebuilt(skeleton, offsets=offsets) if offsets else skeleton


def save_personalisation(path: str | os.PathLike, skeleton: Skeleton) -> Path:
    """Write a personalised skeleton's subject, scale factors, marker offsets and located joint centres
    as JSON (atomic)."""
    offsets = {name: [seg, [float(v) for v in p]] for name, (seg, p) in marker_offsets(skeleton).items()}
    s = skeleton.subject
    return write_json(path, {
        "schema": SCHEMA,
        "subject": {"name": s.name, "stature_m": s.stature_m, "mass_kg": s.mass_kg, "sex": s.sex,
                    "population": s.population},
        "scale": {seg: float(f) for seg, f in skeleton.scale.items()},
        "marker_offsets_m": offsets,
        "joint_centres_m": {k: [float(v) for v in p] for k, p in skeleton.located_centres.items()},
    })


def load_personalisation(path: str | os.PathLike) -> Skeleton:
    """Rebuild the Skeleton saved by ``save_personalisation``."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        subject = Subject(**doc["subject"])
        scale = {k: float(v) for k, v in doc["scale"].items()}
        offsets = {k: (seg, np.asarray(p, float)) for k, (seg, p) in doc["marker_offsets_m"].items()}
        centres = {k: np.asarray(p, float) for k, p in (doc.get("joint_centres_m") or {}).items()}
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise SkeletonError(
            f"{path}: not a personalisation file ({type(exc).__name__}: {exc}). "
            "Write it again with posture.scale.save_personalisation."
        ) from None
    try:
        return build_skeleton(subject, scale=scale, marker_offsets=offsets, joint_centres=centres or None)
    except SkeletonError as exc:
        raise SkeletonError(f"{path}: {exc} Write it again with posture.scale.save_personalisation.") from None


#: the cache file's suffix per ``girdle`` choice (None, the default, keeps the names of earlier versions)
_GIRDLE_KEY = {None: "", True: "_girdle", False: "_nogirdle"}


def personalisation_cache(subject: Subject, static_sha256: str, cache_dir: str | os.PathLike | None, *,
                          girdle: bool | None = None) -> Path | None:
    """Where ``personalise_cached`` keeps the personalisation of ``subject`` from one static trial (and
    a forced girdle choice: ``personalise``'s ``girdle``)."""
    if cache_dir is None:
        return None
    safe = "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in subject.name)
    return Path(cache_dir) / (f"{safe}_{subject.sex}_{subject.stature_m:.3f}m_{subject.mass_kg:.1f}kg_"
                              f"{subject.population}_{static_sha256[:16]}{_GIRDLE_KEY[girdle]}.json")


def personalise_cached(skeleton: Skeleton, static_path: str | os.PathLike, *, static_sha256: str,
                       cache_dir: str | os.PathLike | None = None, up_axis: str | None = None,
                       girdle: bool | None = None, static_capture: Capture | None = None) -> tuple[Skeleton, bool]:
    """``personalise`` once per subject and static trial; later calls reuse the saved result.

    The personalisation of a subject (name, body and segment tables) from one static trial
    (its sha256) is kept in ``cache_dir`` as ``save_personalisation`` JSON, so the motion trials
    of that subject in a batch are scaled alike and the static fit runs once. Returns the
    skeleton and whether it came from the cache. ``static_capture``: the static trial already read
    (``read_capture(static_path, up_axis=up_axis)``), so that it is not read a second time.
    """
    from .io import read_capture

    path = personalisation_cache(skeleton.subject, static_sha256, cache_dir, girdle=girdle)
    if path is not None and path.is_file():
        try:
            cached = load_personalisation(path)
            if cached.subject == skeleton.subject:
                return cached, True
        except SkeletonError:
            pass  # unreadable (e.g. written by an older version): personalise again and replace it
    if static_capture is None:
        static_capture = read_capture(static_path, up_axis=up_axis)
    out = personalise(skeleton, static_capture, girdle=girdle)
    if path is not None:
        save_personalisation(path, out)
    return out, False


#: the static trial ``skeleton_for`` personalised each skeleton on, by the skeleton's identity (weak: it goes with the
#: skeleton). ``Skeleton`` has no field for it (skeletons/ knows no Capture), and without it a script's
#: ``analyse_trial(capture, skeleton_for(subject, static=...))`` skipped the check that the static trial is this
#: subject's, which ``posture process`` makes (a walkthrough: a wrong static trial gave 'poor', not 'failed').
_STATIC_OF: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def static_trial(skeleton: Skeleton) -> Capture | None:
    """The static trial ``skeleton_for`` personalised ``skeleton`` on, None for a skeleton it did not personalise
    (built otherwise, rebuilt, loaded from personalisation.json). ``posture.process.analyse_trial`` checks it
    against the capture by default (``posture.static_match``)."""
    return _STATIC_OF.get(skeleton)


def check_subject(subject: object, where: str) -> Subject:
    """``subject`` when it is a ``Subject``, else a one-line TypeError saying what was given and what to pass (a
    walkthrough: ``skeleton_for((1.68, 62.6, "female"))`` failed with "'tuple' object has no attribute 'sex'")."""
    if isinstance(subject, Subject):
        return subject
    example = "posture.Subject(1.68, 62.6, 'female')"
    if isinstance(subject, (tuple, list)) and 3 <= len(subject) <= 5:
        example = f"posture.Subject{tuple(subject)!r}"[:80]
    raise TypeError(f"{where} takes a Subject (stature_m, mass_kg, sex), not a {type(subject).__name__}: pass {example}.")


def skeleton_for(subject: Subject, *, static: str | os.PathLike | None = None, up_axis: str | None = None,
                 cache_dir: str | os.PathLike | None = None, girdle: bool | None = None,
                 static_capture: Capture | None = None) -> Skeleton:
    """The subject's skeleton, personalised on its static trial when one is given.

    The one path from a subject to the skeleton a capture is fitted with: ``build_skeleton``
    from the anthropometric tables, then ``personalise`` (segment scale factors and marker
    offsets) on the static trial.

    Parameters
    ----------
    subject : who was measured.
    static : static trial (C3D, TRC) of the same subject, markers labelled as in the motion trials.
    up_axis : the static trial's up axis ('y', '+z', ...) when the reader's guess is wrong.
    cache_dir : keep the personalisation here and reuse it for the subject's other trials (one
        fit per subject and static trial, ``personalise_cached``; a batch's ``subjects/`` folder).
    girdle : give the arms a shoulder girdle (True), never (False), or (None) when the static trial has
        scapula markers (``needs_girdle``; without a static trial, None is no girdle).
    static_capture : ``static`` already read by the caller (it is then not read again).

    Returns
    -------
    Skeleton; personalised on ``static``, it remembers that trial (``static_trial``), and
    ``posture.analyse_trial`` checks that the static trial is the capture's subject's, as ``posture
    process`` does.

    Raises
    ------
    TypeError : ``subject`` is not a ``Subject``.
    CaptureError : the static file is missing or unreadable.
    FitError : the static trial has too few of the skeleton's markers.

    Examples
    --------
    >>> from skeletons import Subject
    >>> skeleton = skeleton_for(Subject(1.80, 72.0, "male"))
    >>> skeleton.model.nq
    42
    """
    skeleton = build_skeleton(check_subject(subject, "skeleton_for"), girdle=bool(girdle))
    if static is None:
        return skeleton
    path = Path(static)
    if not path.is_file():
        raise CaptureError(f"{path}: static file not found. Check the path given as static.")
    if static_capture is None:  # read here, not in personalise_cached: the skeleton keeps it for the gate
        from .io import read_capture

        static_capture = read_capture(path, up_axis=up_axis)
    personalised = personalise_cached(skeleton, path, static_sha256=file_sha256(path), cache_dir=cache_dir,
                                      up_axis=up_axis, girdle=girdle, static_capture=static_capture)[0]
    _STATIC_OF[personalised] = static_capture
    return personalised
