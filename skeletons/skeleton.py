"""Skeleton: a Pinocchio model of a seated human with its marker and joint-centre frames."""
from __future__ import annotations

from dataclasses import dataclass, field, fields
from types import MappingProxyType
from typing import Mapping

import numpy as np
import pandas as pd
import pinocchio as pin

from .anthropometry import GIRDLE_SEGMENTS, SEGMENTS
from .errors import SkeletonError
from .types import Subject


@dataclass(frozen=True, eq=False)  # eq=False: pin.Model and DataFrame have no single-bool ==
class Skeleton:
    """A subject's skeleton. Built by ``skeletons.build_skeleton``; never mutated.

    Attributes
    ----------
    model : pin.Model
        Free-flyer pelvis (q[:7] = xyz m, quaternion xyzw) then one revolute joint per degree
        of freedom, named ``<dof>_<side>`` with OpenSim's names and signs where its standard
        models have the degree of freedom (``hip_flexion_l``, ``knee_angle_r``, ``lumbar_extension``;
        ``skeletons.build.JOINT_TABLE``, docs/CONTRACTS.md).
    subject : Subject
    segments : DataFrame
        ``skeletons.anthropometry.segment_table`` of the subject, lengths, COM distances and
        radii of gyration multiplied by ``scale`` (masses unchanged).
    marker_frames : mapping marker name -> frame id (OP_FRAME on the marker's segment)
    joint_centre_frames : mapping joint-centre name -> frame id (``hip_l``, ``knee_l``, ``c7``, ...)
    marker_segments : mapping marker name -> segment name
    joints : mapping joint name (``hip_l``) -> tuple of q indices of its degrees of freedom
    joint_segments : mapping joint name -> segment it moves (its child)
    scale : mapping segment -> scale factor applied to its lengths (1 when not personalised)
    neutral : (nq,) neutral seated configuration
    located_centres : mapping joint centre (``hip_l``) -> (3,) position in its parent's frame, m, of
        the joint centres located on motion (``build_skeleton(..., joint_centres=...)``); empty when
        every centre is the landmark table's
    """

    model: pin.Model
    subject: Subject
    segments: pd.DataFrame
    marker_frames: Mapping[str, int]
    joint_centre_frames: Mapping[str, int]
    marker_segments: Mapping[str, str]
    joints: Mapping[str, tuple[int, ...]]
    joint_segments: Mapping[str, str]
    scale: Mapping[str, float]
    neutral: np.ndarray = field(repr=False)
    personalised: bool = False
    located_centres: Mapping[str, tuple[float, float, float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("marker_frames", "joint_centre_frames", "marker_segments", "joints", "joint_segments", "scale",
                     "located_centres"):
            object.__setattr__(self, name, MappingProxyType(dict(getattr(self, name))))
        neutral = np.array(self.neutral, float)
        if neutral.shape != (self.model.nq,):
            raise SkeletonError(
                f"{self.subject.name}: neutral q has {neutral.size} values; the model has nq={self.model.nq}."
            )
        neutral.setflags(write=False)
        object.__setattr__(self, "neutral", neutral)

    def __reduce__(self):
        """Pickled and deep-copied through the constructor (a mapping proxy does not pickle; ``pin.Model``
        does), so a skeleton can be sent to a worker process."""
        values = (getattr(self, f.name) for f in fields(self))
        return type(self), tuple(dict(v) if isinstance(v, MappingProxyType) else v for v in values)

    @property
    def name(self) -> str:
        return self.subject.name

    @property
    def segment_names(self) -> tuple[str, ...]:
        """The body segments with a frame: ``SEGMENTS``, then the girdle's scapulae when it has one."""
        return SEGMENTS + tuple(g for g in GIRDLE_SEGMENTS if self.model.existFrame(g))

    @property
    def has_girdle(self) -> bool:
        """Whether the arms hang from a shoulder girdle (``build_skeleton(..., girdle=True)``)."""
        return self.model.existFrame(GIRDLE_SEGMENTS[0])

    def neutral_q(self) -> np.ndarray:
        """(nq,) a neutral seated posture (hips 90 deg flexed, knees 100 deg included), a copy."""
        return self.neutral.copy()

    def joint_ids(self, joint: str) -> tuple[int, ...]:
        """Pinocchio joint ids of a joint group's degrees of freedom, in order (``hip_l`` ->
        the ids of ``hip_flexion_l``, ``hip_adduction_l``, ``hip_rotation_l``)."""
        idx = self.joints[joint]
        by_q = {self.model.joints[j].idx_q: j for j in range(2, self.model.njoints)}
        return tuple(by_q[i] for i in idx)

    def check_q(self, q: np.ndarray) -> np.ndarray:
        """``q`` as a float array of shape (..., nq), or a SkeletonError naming both sizes."""
        q = np.asarray(q, float)
        if q.shape[-1:] != (self.model.nq,):
            raise SkeletonError(
                f"q has {q.shape[-1] if q.ndim else 1} values; skeleton '{self.name}' has nq={self.model.nq}."
            )
        return q

    def frame_positions(self, q: np.ndarray, frames: Mapping[str, int], data: pin.Data | None = None) -> dict[str, np.ndarray]:
        """World positions (m) of named frames at configuration ``q`` (nq,)."""
        data = self.model.createData() if data is None else data
        pin.framesForwardKinematics(self.model, data, self.check_q(q))
        return {name: data.oMf[fid].translation.copy() for name, fid in frames.items()}

    def marker_positions(self, q: np.ndarray, data: pin.Data | None = None) -> dict[str, np.ndarray]:
        """World positions (m) of every marker frame at ``q``."""
        return self.frame_positions(q, self.marker_frames, data)

    def joint_centres(self, q: np.ndarray, data: pin.Data | None = None) -> dict[str, np.ndarray]:
        """World positions (m) of every joint-centre frame at ``q``."""
        return self.frame_positions(q, self.joint_centre_frames, data)

