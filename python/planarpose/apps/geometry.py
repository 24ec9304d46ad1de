"""Pose records and comparisons for the applications.

Poses follow planarpose's convention: ``X_c = R·X_o + t`` (camera x right, y down, z forward).
Every pose, rotation, projection and rotation angle is computed by the Rust core
(:func:`planarpose.solve`, :func:`planarpose.rotation_angle`, :class:`planarpose.Camera`...);
this module only records and compares them.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any

import numpy as np

import planarpose


@dataclass
class CandidateRecord:
    """One pose hypothesis, with the names of :class:`planarpose.Candidate`: rotation ``R``
    (3, 3), translation ``t`` (3,) in object units, rotation vector ``rvec`` (3,) in radians,
    ``rms`` reprojection error in pixels, ``in_front`` (every point has z > 0), and
    ``covariance`` (6, 6) over (rvec, t) when the solve computed one (else None)."""

    R: np.ndarray
    t: np.ndarray
    rvec: np.ndarray
    rms: float
    in_front: bool
    covariance: np.ndarray | None = None

    @classmethod
    def from_candidate(cls, c: Any) -> CandidateRecord:
        return cls.from_arrays(c.R, c.t, c.rvec, c.rms, c.in_front, getattr(c, "covariance", None))

    @classmethod
    def from_arrays(cls, R, t, rvec, rms, in_front, covariance=None) -> CandidateRecord:
        return cls(
            R=np.asarray(R, float).reshape(3, 3),
            t=np.asarray(t, float).reshape(3),
            rvec=np.asarray(rvec, float).reshape(3),
            rms=float(rms),
            in_front=bool(in_front),
            covariance=None if covariance is None else np.asarray(covariance, float).reshape(6, 6),
        )

    def to_dict(self) -> dict:
        """The fields of :meth:`planarpose.Candidate.to_dict`: the covariance only when there is one."""
        d = {"R": self.R, "t": self.t, "rvec": self.rvec, "rms": self.rms, "in_front": self.in_front}
        if self.covariance is not None:
            d["covariance"] = self.covariance
        return d


def candidates_of(solution: Any) -> list[CandidateRecord]:
    """Both candidates of a planarpose Solution (or a list of Candidates), best first."""
    return [CandidateRecord.from_candidate(c) for c in solution]


def batch_candidates(batch: planarpose.BatchSolution, i: int) -> list[CandidateRecord]:
    """Both candidates of item ``i`` of a BatchSolution, best first."""
    cov = batch.covariance
    return [
        CandidateRecord.from_arrays(
            batch.R[i, k],
            batch.t[i, k],
            batch.rvec[i, k],
            batch.rms[i, k],
            batch.in_front[i, k],
            None if cov is None else cov[i, k],
        )
        for k in range(2)
    ]


def rotation_deg(Ra: Any, Rb: Any) -> float:
    """Angle of the rotation Raᵀ·Rb in degrees (:func:`planarpose.rotation_angle`)."""
    return math.degrees(planarpose.rotation_angle(Ra, Rb))


def translation_error_pct(t_est: np.ndarray, t_ref: np.ndarray) -> float:
    """100·‖t̂ − t‖ / ‖t‖: the paper's translational error, in percent of the distance."""
    t_ref = np.asarray(t_ref, float)
    return 100.0 * float(np.linalg.norm(np.asarray(t_est, float) - t_ref) / np.linalg.norm(t_ref))


def pose_error(R_est, t_est, R_ref, t_ref) -> dict:
    """Rotation error (deg), translation error (% of distance) and depth error (object units)."""
    return {
        "rotation_deg": rotation_deg(R_est, R_ref),
        "translation_pct": translation_error_pct(t_est, t_ref),
        "depth_error": float(np.asarray(t_est, float)[2] - np.asarray(t_ref, float)[2]),
    }


def compose(R_outer, t_outer, R_inner, t_inner) -> tuple[np.ndarray, np.ndarray]:
    """The pose X ↦ R_outer·(R_inner·X + t_inner) + t_outer: e.g. a board's pose in the camera
    after a marker's pose in the board gives the marker's pose in the camera."""
    R_outer = np.asarray(R_outer, float)
    return R_outer @ np.asarray(R_inner, float), R_outer @ np.asarray(t_inner, float) + np.asarray(t_outer, float)


def rigid_fit(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares proper rigid transform (R, t) with dst ≈ R·src + t (Kabsch): where a
    marker's own frame sits in its board's frame. The core has no point-set alignment; this is
    its only home."""
    src = np.asarray(src, float)
    dst = np.asarray(dst, float)
    cs, cd = src.mean(0), dst.mean(0)
    H = (src - cs).T @ (dst - cd)
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    return R, cd - R @ cs


def as_camera(camera: Any) -> planarpose.Camera:
    """A :class:`planarpose.Camera` from a Camera, a (K, dist) pair (OpenCV's model), a bare K,
    or a calibration file path (or inline ``[fisheye:]fx,fy,cx,cy`` string), read with
    :func:`planarpose.camera_io.load_camera`, which knows every supported calibration format and
    both models (OpenCV's and fisheye)."""
    if isinstance(camera, planarpose.Camera):
        return camera
    if isinstance(camera, (str, os.PathLike)):
        from planarpose.camera_io import load_camera

        return load_camera(camera)
    if isinstance(camera, (tuple, list)) and len(camera) == 2:
        K, dist = camera
    else:
        K, dist = camera, None
    try:
        return planarpose.Camera(K, dist)
    except planarpose.PlanarPoseError as e:
        raise planarpose.PlanarPoseError(
            f"camera must be a planarpose.Camera, (K, dist), a 3x3 matrix or a calibration file path ({e})"
        ) from None
