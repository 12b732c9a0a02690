"""The project's one exception hierarchy: every error raised on purpose is a ``PostureError``.

It lives in the lowest layer so that every package (skeletons, posture, kb, viewer) raises
the same types, and a caller catches them all in one place (``except PostureError``) or one
kind by its class; each also derives from the built-in a caller may expect (``ValueError``,
``RuntimeError``). Messages read ``<where>: <what is wrong, with values>. <what to do>.``
"""
from __future__ import annotations


class PostureError(Exception):
    """Root of every error the project raises on purpose."""


class CaptureError(PostureError, ValueError):
    """A capture file cannot be read, or its content is unusable."""


class SkeletonError(PostureError, ValueError):
    """A subject lies outside the anthropometric tables, or a skeleton is inconsistent."""


class FitError(PostureError, RuntimeError):
    """Inverse kinematics did not converge, or the residual is too high."""


class VibrationError(PostureError, ValueError):
    """A vibration model, signal or parameter set is invalid."""


class KnowledgeBaseError(PostureError, ValueError):
    """The knowledge base cannot be read, built or queried as asked.

    ``code``: which refusal it is, where a caller acts on that and not on the words (``kb.builder.SkipCode``: the
    build groups the trial folders it skips by it), else None.
    """

    def __init__(self, *args: object, code: object = None) -> None:
        super().__init__(*args)
        self.code = code


class GapError(PostureError, ValueError):
    """A sim-to-real gap diagnosis cannot run on the data given."""


class ViewerError(PostureError, RuntimeError):
    """The viewer cannot start or show what was asked."""


class FilterError(PostureError, ValueError):
    """A filter cannot be applied with the rate and cut-off given."""


class PackageError(PostureError, ValueError):
    """A vehicle-package file is unreadable or inconsistent."""


class BatchError(PostureError, ValueError):
    """The manifest or the batch options cannot be used."""


class ComfortError(PostureError, ValueError):
    """A comfort-range table or a comfort input is unusable."""
