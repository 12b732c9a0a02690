"""What the sign of a joint-moment column means, in words (no imports: the command line prints it
and ``posture --help`` stays light).

``torque_l5s1_nm`` is the internal L5/S1 moment, positive in the flexion sense (``posture.torques``;
docs/CONTRACTS.md): a trunk held up by the back muscles gives a negative, extensor moment.
"""
from __future__ import annotations


def l5s1_sense(moment_nm: float) -> str:
    """``extensor`` or ``flexor``: what the sign of ``torque_l5s1_nm`` means."""
    return "extensor" if moment_nm < 0 else "flexor"
