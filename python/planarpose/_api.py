"""The public Python API over the Rust core: input normalisation and result objects.

All numerics happen in Rust (``planarpose._planarpose``); this module converts inputs to
C-contiguous float64 arrays with clear errors and wraps the returned arrays.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import List, Optional

import numpy as np

from . import _planarpose as _core

PlanarPoseError = _core.PlanarPoseError


def _f64(x, name: str) -> np.ndarray:
    """``x`` as a C-contiguous float64 array, or a PlanarPoseError naming ``name``."""
    if isinstance(x, np.ndarray) and x.dtype == np.float64 and x.flags.c_contiguous:
        return x
    try:
        a = np.asarray(x)
        if a.dtype.kind not in "fiub":
            raise TypeError(f"dtype {a.dtype}")
        return np.ascontiguousarray(a, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise PlanarPoseError(f"{name} must be a numeric array convertible to float64 ({e})") from None


def _dist(d, name: str = "dist_coeffs") -> Optional[np.ndarray]:
    if d is None:
        return None
    a = _f64(d, name).ravel()
    return a if a.size else None


#: One pose hypothesis (implemented in Rust): ``X_cam = R @ X_obj + t``.
#: Attributes: ``R`` (3, 3) rotation (proper, det +1); ``t`` (3,) translation in object units;
#: ``rvec`` (3,) Rodrigues vector (radians, correct at 180 degrees); ``rms`` RMS reprojection
#: error sqrt(mean_i |proj_i - obs_i|^2) in pixels (normalised units for ``*_normalized``);
#: ``in_front`` True when every object point has z > 0; ``T`` (4, 4); ``to_dict()``.
Candidate = _core.Candidate

#: The two IPPE candidates, best (lowest RMS) first (implemented in Rust). A sequence of 2
#: Candidates; ``best``; ``ambiguity`` = rms of the second / rms of the first (>= 1; near 1 the
#: data cannot tell the two poses apart); ``to_dict()``.
Solution = _core.Solution

Sequence.register(Solution)


class BatchSolution:
    """Results of a batch: arrays over M problems, both candidates each, best first.

    Attributes:
        R: (M, 2, 3, 3); t: (M, 2, 3); rvec: (M, 2, 3); rms: (M, 2) pixels; in_front: (M, 2).
        ok: (M,) bool; a failed item has NaN outputs, ``ok`` False and a reason.
        reasons: list of M entries, None for solved items, the error message otherwise.
    """

    __slots__ = ("R", "_packed", "in_front", "ok", "reasons", "rms", "rvec", "t")

    def __init__(self, raw):
        packed, self.ok, failed, messages = raw
        m = packed.shape[0]
        self.reasons = [None] * m
        for i, msg in zip(failed.tolist(), messages):
            self.reasons[i] = msg
        self._packed = packed
        self.R = packed[..., :9].reshape(m, 2, 3, 3)
        self.t = packed[..., 9:12]
        self.rvec = packed[..., 12:15]
        self.rms = packed[..., 15]
        self.in_front = packed[..., 16] != 0

    def __len__(self) -> int:
        return len(self.ok)

    @property
    def ambiguity(self) -> np.ndarray:
        """(M,) rms of the second candidate over rms of the first (NaN for failed items)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            a = self.rms[:, 1] / self.rms[:, 0]
        both_exact = (self.rms[:, 0] == 0) & (self.rms[:, 1] == 0)
        a[both_exact] = 1.0
        return a

    def solution(self, i: int) -> Solution:
        """Item ``i`` as a Solution (raises PlanarPoseError with its reason if it failed)."""
        if not self.ok[i]:
            raise PlanarPoseError(self.reasons[i])
        return _core.solution_from_packed(np.ascontiguousarray(self._packed[i]))

    def __repr__(self) -> str:
        return f"BatchSolution(M={len(self)}, failed={int((~self.ok).sum())})"


def solve(
    object_points,
    image_points,
    camera_matrix,
    dist_coeffs=None,
    *,
    homography: str = "ho",
    u0=None,
    refine: bool = False,
) -> Solution:
    """IPPE pose of a planar target from n >= 4 correspondences in pixels.

    Args:
        object_points: (N, 3) coplanar points (any plane, any units) or (N, 2) points on z = 0.
        image_points: (N, 2) pixel coordinates.
        camera_matrix: (3, 3) intrinsic matrix K.
        dist_coeffs: OpenCV distortion coefficients (4, 5, 8, 12 or 14 values) or None.
        homography: "ho" (Harker & O'Leary, default) or "dlt" (normalised DLT); other estimators
            when the build provides them.
        u0: optional point on the plane (object coordinates) where IPPE takes its local
            transform; default the centroid (the paper's choice).
        refine: refine both candidates on the reprojection error and re-sort them.

    Returns:
        Solution: both candidates best first, RMS in pixels.
    """
    return _core.solve(
        _f64(object_points, "object_points"),
        _f64(image_points, "image_points"),
        _f64(camera_matrix, "camera_matrix"),
        _dist(dist_coeffs),
        homography,
        None if u0 is None else _f64(u0, "u0").ravel(),
        refine,
    )


def solve_normalized(
    object_points, normalized_points, *, homography: str = "ho", u0=None, refine: bool = False
) -> Solution:
    """IPPE from (N, 2) undistorted normalised image coordinates (``K^-1 [x, y, 1]``).

    Same as :func:`solve`, with RMS in normalised image units.
    """
    return _core.solve_normalized(
        _f64(object_points, "object_points"),
        _f64(normalized_points, "normalized_points"),
        homography,
        None if u0 is None else _f64(u0, "u0").ravel(),
        refine,
    )


def solve_square(corners, side_length, camera_matrix, dist_coeffs=None, *, refine: bool = False) -> Solution:
    """IPPE pose of a square marker from its 4 corners in pixels.

    Args:
        corners: (4, 2) pixels in OpenCV's SOLVEPNP_IPPE_SQUARE / ArUco order, i.e. the images
            of object points (-s/2, s/2, 0), (s/2, s/2, 0), (s/2, -s/2, 0), (-s/2, -s/2, 0).
        side_length: s > 0, in the units wanted for t.
        camera_matrix: (3, 3) K; dist_coeffs: OpenCV coefficients or None.
        refine: refine both candidates on the reprojection error and re-sort them.
    """
    try:
        s = float(side_length)
    except (TypeError, ValueError):
        raise PlanarPoseError(f"side_length must be a number, got {side_length!r}") from None
    return _core.solve_square(
        _f64(corners, "corners"), s, _f64(camera_matrix, "camera_matrix"), _dist(dist_coeffs), refine
    )


def solve_square_normalized(corners, side_length) -> Solution:
    """:func:`solve_square` with (4, 2) corners in undistorted normalised coordinates."""
    try:
        s = float(side_length)
    except (TypeError, ValueError):
        raise PlanarPoseError(f"side_length must be a number, got {side_length!r}") from None
    return _core.solve_square_normalized(_f64(corners, "corners"), s)


def solve_batch(
    object_points, image_points, camera_matrix, dist_coeffs=None, *, homography: str = "ho"
) -> BatchSolution:
    """IPPE over M problems at once, in parallel over cores for large M.

    Args:
        object_points: (M, N, 3|2) per-problem points, or (N, 3|2) shared by every problem.
        image_points: (M, N, 2) pixels.
        camera_matrix, dist_coeffs: shared by every problem.

    A bad item does not stop the batch: its outputs are NaN, ``ok[i]`` is False and
    ``reasons[i]`` says why.
    """
    return BatchSolution(
        _core.solve_batch(
            _f64(object_points, "object_points"),
            _f64(image_points, "image_points"),
            _f64(camera_matrix, "camera_matrix"),
            _dist(dist_coeffs),
            homography,
        )
    )


def solve_square_batch(corners, side_length, camera_matrix, dist_coeffs=None) -> BatchSolution:
    """:func:`solve_square` over (M, 4, 2) corners, in parallel over cores for large M."""
    try:
        s = float(side_length)
    except (TypeError, ValueError):
        raise PlanarPoseError(f"side_length must be a number, got {side_length!r}") from None
    return BatchSolution(
        _core.solve_square_batch(_f64(corners, "corners"), s, _f64(camera_matrix, "camera_matrix"), _dist(dist_coeffs))
    )


def ippe(v, J):
    """Algorithm 1 of the paper: ``(gamma, R1, R2)`` from v (2,) and J (2, 2).

    v is the image (normalised coordinates) of the point where the local transform is taken,
    J the 2x2 Jacobian of the model-to-image transform there. gamma > 0 is the inverse depth of
    that point; R1 and R2 are the two rotations (R2 is R1 reflected about the plane whose
    normal is the line of sight through v).
    """
    return _core.ippe(_f64(v, "v"), _f64(J, "J"))


def homography(model_points, image_points, method: str = "ho") -> np.ndarray:
    """(3, 3) homography H with H[2,2] = 1 mapping (N, 2) model points to (N, 2) image points.

    ``method``: "ho" (Harker & O'Leary), "dlt" (normalised DLT), "four_point" (exact, N = 4),
    and the other estimators of the build (see ``homography_methods()``).
    """
    return _core.homography(_f64(model_points, "model_points"), _f64(image_points, "image_points"), method)


def methods() -> list:
    """Every pose method of this build: dicts with name, min_points, max_solutions, exact, citation."""
    return _core.methods_info()


_ESTIMATE_OPTIONS = {"homography", "seed", "max_iterations", "u0"}


def estimate(
    method: str, object_points, image_points, camera_matrix=None, dist_coeffs=None, **options
) -> List[Candidate]:
    """Runs any pose method of the family (see :func:`methods`); candidates best first.

    Args:
        method: a name from ``methods()``, e.g. "ippe", "epnp", "rpnp", "rpp_sp".
        object_points: (N, 3) coplanar or (N, 2) on z = 0.
        image_points: (N, 2) pixels when ``camera_matrix`` is given, else normalised coordinates.
        options: ``homography`` (estimator for homography-based methods), ``seed`` (for
            methods that sample), ``max_iterations``, ``u0``. Unknown options are errors.
    """
    unknown = set(options) - _ESTIMATE_OPTIONS
    if unknown:
        raise PlanarPoseError(f"unknown option(s) {sorted(unknown)}; expected some of {sorted(_ESTIMATE_OPTIONS)}")
    u0 = options.get("u0")
    return _core.estimate(
        method,
        _f64(object_points, "object_points"),
        _f64(image_points, "image_points"),
        None if camera_matrix is None else _f64(camera_matrix, "camera_matrix"),
        _dist(dist_coeffs),
        options.get("homography", "ho"),
        int(options.get("seed", 0)),
        int(options.get("max_iterations", 100)),
        None if u0 is None else _f64(u0, "u0").ravel(),
    )
