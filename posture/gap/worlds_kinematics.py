"""Kinematics worlds the diagnosis did not build: effects injected into the marker data of real captures.

The project's own skeleton generates no data here. A real capture (the three sit-to-stands of the
AddBiomechanics subject, the Plug-in Gait sample, OpenSim's subject01 walk) keeps its real motion, its real soft
tissue and its real noise; one effect is added to its marker trajectories, in frames taken from
the markers themselves (never from the diagnosis's fitted skeleton):

- ``marker_offset``: one marker moved by a constant vector in its segment's frame. The frame is
  the rigid motion of the other markers of that segment (least-squares rotation of their
  constellation onto its shape at the reference frame, Kabsch), so the marker rides on the
  segment as a marker stuck 2-3 cm off its place would.
- ``joint_centre``: a hip joint centre moved by a constant vector in the pelvis frame (the rigid
  motion of the pelvis markers): every marker of that thigh, shank and foot is translated by the
  pelvis-fixed vector, as if the femur turned about a centre elsewhere in the pelvis.

The skeleton is personalised from the unmoved static trial, as a laboratory would, and, where the
subject has other motion trials (Subject4 has three sit-to-stands), its legs' placement on the
pelvis is located on those other trials (``posture.hip_centres``: each hip with its leg moved where
those trials put it; not a functional centre of rotation): never on the trial the effect is
injected into, so its own hip error and the injected one stay in the world. On STS1 the static
trial's right hip is 22-26 mm from where each of the subject's three trials puts it; a 2 cm shift
injected on top of that would leave a world whose hip error is not the 2 cm injected.
``sts_weak_legs`` and ``sts_asym`` are the subject's two other trials as worlds of their own (each
with the hips of the remaining two), added after the verdict's ``_outranked`` rule was chosen on
STS1's injections, to check it elsewhere.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from skeletons.datafiles import data_path
from skeletons.errors import GapError
from skeletons.skeleton import Skeleton
from skeletons.types import Subject

from posture.hip_centres import locate_hip_centres
from posture.io import read_capture
from posture.scale import skeleton_for
from posture.types import Capture

#: markers of the pelvis frame (the capture's own pelvis landmarks)
PELVIS_MARKERS = ("LASI", "RASI", "LPSI", "RPSI", "SACR")
#: the segments whose markers a moved hip centre carries
HIP_CHAIN = ("thigh", "shank", "foot")
#: fewest markers (besides the moved one) that define a segment's frame
MIN_FRAME_MARKERS = 3


@dataclass(frozen=True)
class Injection:
    """What was added to a capture: the effect, where, the vector (reference frame axes, m)."""

    effect: str | None
    where: str = ""
    vector_m: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def size_m(self) -> float:
        return float(np.linalg.norm(self.vector_m))


def _kabsch(ref: np.ndarray, cur: np.ndarray) -> np.ndarray:
    """Rotation R with cur - mean ~ R (ref - mean), for (K, 3) point sets."""
    a, b = ref - ref.mean(axis=0), cur - cur.mean(axis=0)
    u, _, vt = np.linalg.svd(b.T @ a)
    d = np.sign(np.linalg.det(u @ vt))
    return u @ np.diag([1.0, 1.0, d]) @ vt


def marker_frame_rotations(capture: Capture, labels: tuple[str, ...], *, reference: int | None = None) -> np.ndarray:
    """(T, 3, 3) rotation of the constellation of ``labels`` from the reference frame to each frame.

    The reference is the first frame where all of them are present (or ``reference``); a frame
    where fewer than ``MIN_FRAME_MARKERS`` of them are present keeps the previous rotation.
    """
    idx = [capture.labels.index(l) for l in labels]
    X = capture.positions_m[:, idx]
    ok = ~np.isnan(X).any(axis=2)
    full = np.flatnonzero(ok.all(axis=1))
    if reference is None:
        if not len(full):
            raise GapError(f"{capture.source or 'capture'}: markers {', '.join(labels)} are never all present "
                           "together; they cannot define a segment frame. Pick markers seen in one frame.")
        reference = int(full[0])
    ref = X[reference]
    R = np.empty((len(X), 3, 3))
    last = np.eye(3)
    for t in range(len(X)):
        use = ok[t] & ok[reference]
        if use.sum() >= MIN_FRAME_MARKERS:
            last = _kabsch(ref[use], X[t, use])
        R[t] = last
    return R


def segment_frame_markers(skeleton: Skeleton, capture: Capture, segment: str,
                          exclude: tuple[str, ...] = ()) -> tuple[str, ...]:
    """Markers of the capture on ``segment`` (by the skeleton's marker table), without ``exclude``."""
    out = tuple(l for l in capture.labels if skeleton.marker_segments.get(l) == segment and l not in exclude
                and not np.isnan(capture.positions_m[:, capture.labels.index(l)]).all())
    if len(out) < MIN_FRAME_MARKERS:
        raise GapError(f"{segment}: only {len(out)} other markers ({', '.join(out) or 'none'}) on it in "
                       f"{capture.source or 'the capture'}; a segment frame needs {MIN_FRAME_MARKERS}. "
                       "Move a marker of a segment with a cluster.")
    return out


def _with_positions(capture: Capture, X: np.ndarray, note: str) -> Capture:
    return replace(capture, positions_m=X, notes=capture.notes + (note,))


def move_marker(capture: Capture, skeleton: Skeleton, marker: str, vector_m) -> tuple[Capture, Injection]:
    """The capture with ``marker`` moved by ``vector_m`` (m, its segment's frame at the reference frame)."""
    if marker not in capture.labels or marker not in skeleton.marker_segments:
        raise GapError(f"{marker}: not a marker of both the capture and the skeleton. Use one of "
                       f"{', '.join(l for l in capture.labels if l in skeleton.marker_segments)}.")
    segment = skeleton.marker_segments[marker]
    R = marker_frame_rotations(capture, segment_frame_markers(skeleton, capture, segment, (marker,)))
    v = np.asarray(vector_m, float)
    X = np.array(capture.positions_m)
    X[:, capture.labels.index(marker)] += R @ v
    return (_with_positions(capture, X, f"injected: {marker} moved {1000 * np.linalg.norm(v):.0f} mm on {segment}"),
            Injection("marker_offset", marker, tuple(float(x) for x in v)))


def move_hip_centre(capture: Capture, skeleton: Skeleton, side: str, vector_m) -> tuple[Capture, Injection]:
    """The capture as if the ``side`` hip centre sat ``vector_m`` (m, pelvis frame at the reference
    frame) from where it is: the thigh, shank and foot markers of that side translate with the pelvis."""
    if side not in ("l", "r"):
        raise GapError(f"side {side!r}: use 'l' or 'r'.")
    pelvis = tuple(l for l in PELVIS_MARKERS if l in capture.labels)
    if len(pelvis) < MIN_FRAME_MARKERS:
        raise GapError(f"{capture.source or 'capture'}: pelvis markers {', '.join(pelvis) or 'none'}; the pelvis "
                       f"frame needs {MIN_FRAME_MARKERS} of {', '.join(PELVIS_MARKERS)}.")
    R = marker_frame_rotations(capture, pelvis)
    v = np.asarray(vector_m, float)
    chain = {f"{s}_{side}" for s in HIP_CHAIN}
    moved = [i for i, l in enumerate(capture.labels) if skeleton.marker_segments.get(l) in chain]
    X = np.array(capture.positions_m)
    X[:, moved] += (R @ v)[:, None, :]
    return (_with_positions(capture, X, f"injected: hip_{side} centre moved {1000 * np.linalg.norm(v):.0f} mm"),
            Injection("joint_centre", f"hip_{side}", tuple(float(x) for x in v)))


# --- the bundled real captures as worlds ----------------------------------------------------------

_S4 = ("mocap", "nimblephysics", "data", "grf", "Subject4", "MarkerData")
#: name -> (motion, static trial, subject) of the bundled real captures (data/mocap, see its SOURCES.md)
REAL_CAPTURES: dict[str, tuple[tuple[str, ...], tuple[str, ...], Subject]] = {
    "sts1": (_S4 + ("STS1.trc",), _S4 + ("static1.trc",),
             Subject(1.68, 62.6, "female", name="S4")),  # documented body: data/demo/SOURCES.md
    "sts_weak_legs": (_S4 + ("STSweakLegs1.trc",), _S4 + ("static1.trc",), Subject(1.68, 62.6, "female", name="S4")),
    "sts_asym": (_S4 + ("STSAsym1.trc",), _S4 + ("static1.trc",), Subject(1.68, 62.6, "female", name="S4")),
    "plug_in_gait": (("mocap", "BTKData", "Input", "C3DSamples", "PiG", "PiG_Motion-FlatFoot-Full.c3d"),
                     ("mocap", "BTKData", "Input", "C3DSamples", "PiG", "PiG_Calibration-FlatFoot-Full.c3d"),
                     Subject(1.505, 47.5, "female", name="PiG")),
    "subject01": (("mocap", "opensim-models", "Pipelines", "Gait2354_Simbody", "subject01_walk1.trc"),
                  ("mocap", "opensim-models", "Pipelines", "Gait2354_Simbody", "subject01_static.trc"),
                  Subject(1.80, 72.6, "male", name="subject01")),
}
#: name -> the subject's other motion trials, where its hips are located (none: the static trial's hips)
HIPS_FROM: dict[str, tuple[tuple[str, ...], ...]] = {
    "sts1": (_S4 + ("STSweakLegs1.trc",), _S4 + ("STSAsym1.trc",)),
    "sts_weak_legs": (_S4 + ("STS1.trc",), _S4 + ("STSAsym1.trc",)),
    "sts_asym": (_S4 + ("STS1.trc",), _S4 + ("STSweakLegs1.trc",)),
}
EFFECTS = ("marker_offset", "joint_centre")
#: sizes of the injected effects, m (drawn uniformly)
OFFSET_RANGE_M = (0.020, 0.030)
HIP_SHIFT_M = 0.020


@lru_cache(maxsize=None)
def load_real(name: str, hips: bool = True) -> tuple[Capture, Skeleton]:
    """The bundled capture ``name`` and its subject's skeleton personalised on the static trial, its
    hips located on the subject's other trials (``HIPS_FROM``) unless ``hips`` is False."""
    if name not in REAL_CAPTURES:
        raise GapError(f"real capture {name!r} is unknown. Use one of {', '.join(REAL_CAPTURES)}.")
    motion, static, subject = REAL_CAPTURES[name]
    skeleton = skeleton_for(subject, static=data_path(*static))
    if hips and name in HIPS_FROM:
        skeleton = locate_hip_centres(skeleton, [read_capture(data_path(*p)) for p in HIPS_FROM[name]]).skeleton
    return read_capture(data_path(*motion)), skeleton


def cluster_markers(capture: Capture, skeleton: Skeleton) -> tuple[str, ...]:
    """Markers of the capture whose segment carries MIN_FRAME_MARKERS others (a frame to move them in)."""
    out = []
    for label in capture.labels:
        seg = skeleton.marker_segments.get(label)
        if seg is None or np.isnan(capture.positions_m[:, capture.labels.index(label)]).all():
            continue
        others = [l for l in capture.labels if l != label and skeleton.marker_segments.get(l) == seg
                  and not np.isnan(capture.positions_m[:, capture.labels.index(l)]).all()]
        if len(others) >= MIN_FRAME_MARKERS:
            out.append(label)
    return tuple(out)


def _direction(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def draw_injection(name: str, rng: np.random.Generator, effect: str | None,
                   size: float | None = None) -> tuple[Capture, Skeleton, Injection]:
    """A real capture with ``effect`` injected at a random place and direction: ``marker_offset`` a
    cluster marker moved 2-3 cm, ``joint_centre`` a hip centre moved 2 cm; None: the capture as it is."""
    capture, skeleton = load_real(name)
    if effect is None:
        return capture, skeleton, Injection(None)
    if effect == "marker_offset":
        marker = str(rng.choice(cluster_markers(capture, skeleton)))
        s = float(rng.uniform(*OFFSET_RANGE_M) if size is None else size)
        moved, inj = move_marker(capture, skeleton, marker, s * _direction(rng))
        return moved, skeleton, inj
    if effect == "joint_centre":
        side = str(rng.choice(["l", "r"]))
        s = HIP_SHIFT_M if size is None else float(size)
        moved, inj = move_hip_centre(capture, skeleton, side, s * _direction(rng))
        return moved, skeleton, inj
    raise GapError(f"real capture worlds inject {', '.join(EFFECTS)}; not {effect!r}.")


def moved_segments(skeleton: Skeleton, injection: Injection) -> set[str]:
    """Segments whose markers an injection moved."""
    if injection.effect == "marker_offset":
        return {skeleton.marker_segments[injection.where]}
    if injection.effect == "joint_centre":
        side = injection.where.rsplit("_", 1)[1]
        return {f"{s}_{side}" for s in HIP_CHAIN}
    return set()
