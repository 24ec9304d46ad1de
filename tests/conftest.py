"""Shared fixtures: seeded generators (seeded from the test's name) and synthetic scenes."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

#: ../shared/data relative to the repository root (CI lays shared/ beside its clone), else
#: /work/shared/data (a git worktree sits deeper than a clone).
DATA = next(
    (
        p
        for p in (Path(__file__).resolve().parents[1].parent / "shared" / "data", Path("/work/shared/data"))
        if p.is_dir()
    ),
    Path(__file__).resolve().parents[1].parent / "shared" / "data",
)

K = np.array([[800.0, 0.0, 320.0], [0.0, 800.0, 240.0], [0.0, 0.0, 1.0]])


@pytest.fixture
def rng(request) -> np.random.Generator:
    """A generator seeded from the test's node id, so a failure replays from its name."""
    seed = int.from_bytes(hashlib.sha256(request.node.nodeid.encode()).digest()[:8], "little")
    return np.random.default_rng(seed)


def rodrigues(rvec) -> np.ndarray:
    rvec = np.asarray(rvec, dtype=float)
    theta = np.linalg.norm(rvec)
    if theta < 1e-300:
        return np.eye(3)
    k = rvec / theta
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(theta) * kx + (1 - np.cos(theta)) * kx @ kx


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
    x = obj @ R.T + t
    return (x[:, :2] / x[:, 2:3]) @ Kmat[:2, :2].T + Kmat[:2, 2]


def rot_err(Ra, Rb) -> float:
    """Angle (rad) of Ra^T Rb, accurate near 0."""
    M = Ra.T @ Rb
    s = 0.5 * np.linalg.norm([M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1]])
    c = 0.5 * (np.trace(M) - 1)
    return float(np.arctan2(s, c))
