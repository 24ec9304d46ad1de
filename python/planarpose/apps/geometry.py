"""Small pose utilities for the applications: records of candidates, pose errors, rotations.

Poses follow planarpose's convention: ``X_c = R·X_o + t`` (camera x right, y down, z forward).
Every pose is computed by planarpose; this module only converts, compares and composes them.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

import planarpose


@dataclass
class CandidateRecord:
    """One pose hypothesis, with the names of :class:`planarpose.Candidate`: rotation ``R``
    (3, 3), translation ``t`` (3,) in object units, rotation vector ``rvec`` (3,) in radians,
    ``rms`` reprojection error in pixels, ``in_front`` (every point has z > 0)."""

    R: np.ndarray
    t: np.ndarray
    rvec: np.ndarray
    rms: float
    in_front: bool

    @classmethod
    def from_candidate(cls, c: Any) -> CandidateRecord:
        return cls.from_arrays(c.R, c.t, c.rvec, c.rms, c.in_front)

    @classmethod
    def from_arrays(cls, R, t, rvec, rms, in_front) -> CandidateRecord:
        return cls(
            R=np.asarray(R, float).reshape(3, 3),
            t=np.asarray(t, float).reshape(3),
            rvec=np.asarray(rvec, float).reshape(3),
            rms=float(rms),
            in_front=bool(in_front),
        )


def candidates_of(solution: Any) -> list[CandidateRecord]:
    """Both candidates of a planarpose Solution (or a list of Candidates), best first."""
    return [CandidateRecord.from_candidate(c) for c in solution]


def ambiguity_of(cands: Sequence[CandidateRecord]) -> float:
    """rms2 / rms1 (inf when the best fit is exact, nan with fewer than two candidates)."""
    if len(cands) < 2:
        return float("nan")
    r1, r2 = cands[0].rms, cands[1].rms
    if r1 <= 0.0:
        return float("inf") if r2 > 0.0 else 1.0
    return r2 / r1


def rotation_angle_deg(Ra: np.ndarray, Rb: np.ndarray) -> float:
    """Angle (degrees) of the rotation Raᵀ·Rb: the paper's rotational error."""
    M = np.asarray(Ra, float).T @ np.asarray(Rb, float)
    c = (np.trace(M) - 1.0) / 2.0
    s = np.linalg.norm([M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1]]) / 2.0
    return math.degrees(math.atan2(s, c))


def translation_error_pct(t_est: np.ndarray, t_ref: np.ndarray) -> float:
    """100·‖t̂ − t‖ / ‖t‖: the paper's translational error, in percent of the distance."""
    t_ref = np.asarray(t_ref, float)
    return 100.0 * float(np.linalg.norm(np.asarray(t_est, float) - t_ref) / np.linalg.norm(t_ref))


def pose_error(R_est, t_est, R_ref, t_ref) -> dict:
    """Rotation error (deg), translation error (% of distance) and depth error (object units)."""
    return {
        "rotation_deg": rotation_angle_deg(R_est, R_ref),
        "translation_pct": translation_error_pct(t_est, t_ref),
        "depth_error": float(np.asarray(t_est, float)[2] - np.asarray(t_ref, float)[2]),
    }


def rodrigues(rvec: np.ndarray) -> np.ndarray:
    """Rotation matrix from a rotation vector (axis × angle)."""
    r = np.asarray(rvec, float).reshape(3)
    th = float(np.linalg.norm(r))
    K = np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])
    if th < 1e-12:
        return np.eye(3) + K
    K /= th
    return np.eye(3) + math.sin(th) * K + (1 - math.cos(th)) * (K @ K)


def rotation_log(R: np.ndarray) -> np.ndarray:
    """Rotation vector of a rotation matrix (robust near 0 and π)."""
    R = np.asarray(R, float)
    c = max(-1.0, min(1.0, (np.trace(R) - 1.0) / 2.0))
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / 2.0
    s = float(np.linalg.norm(w))
    th = math.atan2(s, c)
    if th < 1e-9:
        return w
    if math.pi - th < 1e-6:
        # Near π: axis from the symmetric part.
        A = (R + np.eye(3)) / 2.0
        k = int(np.argmax(np.diag(A)))
        axis = A[:, k] / math.sqrt(max(A[k, k], 1e-300))
        return axis * th
    return w * (th / s)


def rigid_fit(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares proper rigid transform (R, t) with dst ≈ R·src + t (Kabsch)."""
    src = np.asarray(src, float)
    dst = np.asarray(dst, float)
    cs, cd = src.mean(0), dst.mean(0)
    H = (src - cs).T @ (dst - cd)
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    return R, cd - R @ cs


def square_object_points(side: float) -> np.ndarray:
    """Object corners of a square marker in OpenCV's ArUco / SOLVEPNP_IPPE_SQUARE order."""
    s = side / 2.0
    return np.array([[-s, s, 0.0], [s, s, 0.0], [s, -s, 0.0], [-s, -s, 0.0]])


def project(
    points: np.ndarray, R: np.ndarray, t: np.ndarray, K: np.ndarray, dist: np.ndarray | None = None
) -> np.ndarray:
    """Pixels of object points under a pose (OpenCV's projection model; used for drawing)."""
    import cv2

    rvec = rotation_log(R)
    pts, _ = cv2.projectPoints(
        np.asarray(points, float).reshape(-1, 1, 3),
        rvec,
        np.asarray(t, float).reshape(3),
        np.asarray(K, float),
        None if dist is None else np.asarray(dist, float).ravel(),
    )
    return pts.reshape(-1, 2)


@dataclass
class Camera:
    """Intrinsics (3×3 camera matrix) and OpenCV distortion coefficients."""

    K: np.ndarray
    dist: np.ndarray

    def to_dict(self) -> dict:
        return {"camera_matrix": self.K, "distortion_coefficients": self.dist}


def as_camera(camera: Any) -> Camera:
    """A :class:`Camera` from a Camera, a (K, dist) pair, a bare K, or a calibration file path.

    Files (and inline ``fx,fy,cx,cy`` strings) are read with
    :func:`planarpose.camera_io.load_camera`, which knows every supported calibration format.
    """
    if isinstance(camera, Camera):
        return camera
    if isinstance(camera, (str, os.PathLike)):
        from planarpose.camera_io import load_camera

        K, dist = load_camera(camera)
        return Camera(np.asarray(K, float).reshape(3, 3), np.asarray(dist, float).ravel())
    try:
        if isinstance(camera, (tuple, list)) and len(camera) == 2:
            K, dist = camera
            return Camera(
                np.asarray(K, float).reshape(3, 3), np.zeros(0) if dist is None else np.asarray(dist, float).ravel()
            )
        K = np.asarray(camera, float)
    except (TypeError, ValueError) as e:
        raise planarpose.PlanarPoseError(f"camera: (K, dist) needs a 3x3 K and a numeric dist ({e})") from None
    if K.shape == (3, 3):
        return Camera(K, np.zeros(0))
    raise planarpose.PlanarPoseError("camera must be a Camera, (K, dist), a 3x3 matrix or a calibration file path")
