"""A person on one view of the scene: the skinned body and the capsule skeleton of one skeleton.

The Trial view and the Knowledge-base view each own one ``Figure`` under their scene root
(``/trial``, ``/kb``). What is drawn follows the browser's ``Display`` choices: the body
surface, the skeleton (capsules; the trial's markers and residual lines go with it, and the
surface turns see-through so they show), and the comfort colours (each segment in the colour
of its angles' worst comfort verdict, on the surface and the capsules alike). A segment whose
joint the fit held near the neutral posture for lack of markers (summary.json ``held_joints``) is
assumed, not measured: it is drawn grey and see-through on both, whatever the display.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable, Mapping

import numpy as np

from . import scene as sc
from .body import SEE_THROUGH_OPACITY, SkinnedBody
from .panels import segment_colours


def held_segments(skeleton: Any, held_joints: Iterable[str]) -> frozenset[str]:
    """The segments the held joints move (``Skeleton.joint_segments``: a held knee holds the shank)."""
    return frozenset(skeleton.joint_segments[j] for j in held_joints if j in skeleton.joint_segments)


@dataclass
class Display:
    """What a browser chose to see."""

    body: bool = True
    skeleton: bool = False
    comfort: bool = False


class Figure:
    """A skeleton's capsules and, when the subject has one, its skinned body, posed together.

    Parameters
    ----------
    scene : the browser's viser SceneApi
    root : scene path of the owning view
    skeleton : skeletons.Skeleton
    shape : skeletons.body_mesh.BodyShape of the subject, or None (capsules only)
    display : the browser's Display
    """

    def __init__(self, scene: Any, root: str, skeleton: Any, shape: Any, display: Display,
                 body: SkinnedBody | None = None) -> None:
        self.root, self.skeleton = root, skeleton
        # ``body``: the view's meshes of an earlier figure, already rebound to ``shape`` (``SkinnedBody.rebind``)
        if body is None and shape is not None:
            body = SkinnedBody(scene, shape, skeleton, root)
        self.body = body
        self.manikin = sc.Manikin(scene, skeleton, sc.segment_frames(skeleton), root=f"{root}/manikin",
                                  visible=display.skeleton or self.body is None or not display.body)
        self.verdicts: dict[str, str] = {}
        self.held: frozenset[str] = frozenset()
        self.offsets_m: dict[str, np.ndarray] = {}
        self.display = display
        self.apply(display)

    @property
    def subject(self) -> Any:
        return self.skeleton.subject

    @property
    def q(self) -> np.ndarray | None:
        return self.manikin.q

    def apply(self, display: Display) -> None:
        """Show what ``display`` asks for (the capsules stand in when there is no surface)."""
        self.display = display
        self.manikin.show(display.skeleton or self.body is None or not display.body)
        if self.body is not None:
            self.body.set_opacity(SEE_THROUGH_OPACITY if display.skeleton else None)
            self.body.show(display.body)
        self._colour()

    def pose(self, q: np.ndarray) -> None:
        self.manikin.pose(q)
        if self.body is not None:
            self.body.pose(q)

    def set_verdicts(self, verdicts: Mapping[str, str]) -> None:
        """The comfort verdict of each angle in this posture (drawn when the display asks)."""
        self.verdicts = dict(verdicts)
        self._colour()

    def set_held(self, segments: Iterable[str]) -> None:
        """The segments the fit held (``held_segments``): grey and see-through, capsules and surface."""
        self.held = frozenset(segments)
        self.manikin.set_held(self.held)
        if self.body is not None:
            self.body.set_held(self.held)
        self._colour()

    def _colour(self) -> None:
        rgb = segment_colours(self.verdicts) if self.display.comfort else {}
        rgb.update({s: sc.HELD_RGB for s in self.held})  # assumed, whatever its angles' verdicts
        self.manikin.set_colors(rgb)
        if self.body is not None:
            self.body.set_colours(rgb if self.display.comfort or self.held else None)

    def set_offsets(self, offsets_m: Mapping[str, np.ndarray]) -> None:
        """World offsets of segments (the vibration response), applied to capsules and surface."""
        self.offsets_m = dict(offsets_m)
        self.manikin.set_offsets(offsets_m)
        if self.body is not None:
            self.body.set_offsets(offsets_m)

    def placed(self, frames: Mapping[str, int]) -> dict[str, np.ndarray]:
        """World positions of skeleton frames in the posture last shown."""
        return self.manikin.placed(frames)

    def release_body(self) -> SkinnedBody | None:
        """Remove the capsules and hand back the body hidden, for the view's next figure."""
        self.manikin.remove()
        body, self.body = self.body, None
        if body is not None:
            body.show(False)
        return body

    def remove(self) -> None:
        self.manikin.remove()
        if self.body is not None:
            self.body.remove()
