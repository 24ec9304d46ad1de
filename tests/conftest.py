"""Shared fixtures: seeded generators (seeded from the test's name), synthetic scenes, and the
third-party data folder. The geometry (rotations, projection, rotation error) is the Rust
core's, checked against OpenCV's in tests/test_core_api.py."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np
import pytest

import planarpose


def _data_dir() -> Path:
    """$PLANARPOSE_DATA, else ../shared/data beside the repository (CI lays shared/ beside its
    clone), else the workplace's /work/shared/data (for a git worktree)."""
    env = os.environ.get("PLANARPOSE_DATA")
    if env:
        return Path(env)
    beside = Path(__file__).resolve().parents[1].parent / "shared" / "data"
    return beside if beside.is_dir() else Path("/work/shared/data")


DATA = _data_dir()

K = np.array([[800.0, 0.0, 320.0], [0.0, 800.0, 240.0], [0.0, 0.0, 1.0]])

rodrigues = planarpose.rodrigues


@pytest.fixture
def rng(request) -> np.random.Generator:
    """A generator seeded from the test's node id, so a failure replays from its name."""
    seed = int.from_bytes(hashlib.sha256(request.node.nodeid.encode()).digest()[:8], "little")
    return np.random.default_rng(seed)


def facing_pose(rng: np.random.Generator, depth=(4.0, 10.0), max_tilt_deg=75.0, fov=0.3):
    """A plane (object z = 0) facing the camera; returns (R, t)."""
    ray = np.array([rng.uniform(-fov, fov), rng.uniform(-fov, fov), 1.0])
    t = ray * rng.uniform(*depth)
    spin = rodrigues([0, 0, rng.uniform(0, 2 * np.pi)])
    a = rng.uniform(0, 2 * np.pi)
    tilt = rodrigues(np.array([np.cos(a), np.sin(a), 0]) * np.radians(rng.uniform(0, max_tilt_deg)))
    z = np.array([0, 0, 1.0])
    n = ray / np.linalg.norm(ray)
    axis = np.cross(z, n)
    s = np.linalg.norm(axis)
    align = np.eye(3) if s < 1e-15 else rodrigues(axis / s * np.arctan2(s, z @ n))
    return align @ tilt @ spin, t


def project_px(obj, R, t, Kmat=K):
    """Pixels of object points under (R, t) through Kmat (no distortion)."""
    return planarpose.Camera(Kmat).project_points(obj, R, t)


def rot_err(Ra, Rb) -> float:
    """Angle (rad) of Ra^T Rb, accurate near 0."""
    return float(planarpose.rotation_angle(Ra, Rb))
