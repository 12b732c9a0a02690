"""Shared fixtures: bundled data, the optional ../shared folder, temporary output."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data"
MOCAP = DATA / "mocap"
#: the workplace's shared folder, when present (tests that use it skip otherwise)
SHARED = Path(os.environ.get("POSTURE_SHARED", ROOT.parent / "shared"))


@pytest.fixture(scope="session")
def data_dir() -> Path:
    return DATA


@pytest.fixture(scope="session")
def mocap_dir() -> Path:
    return MOCAP


@pytest.fixture(scope="session")
def shared_mocap() -> Path:
    p = SHARED / "data" / "mocap"
    if not p.is_dir():
        pytest.skip("../shared/data/mocap is not present on this machine")
    return p


STS1 = MOCAP / "nimblephysics/data/grf/Subject4/MarkerData/STS1.trc"
STATIC1 = MOCAP / "nimblephysics/data/grf/Subject4/MarkerData/static1.trc"
