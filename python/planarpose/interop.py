"""Drop-in replacements for OpenCV calls, so code written for SOLVEPNP_IPPE switches in one line.

    # before
    n, rvecs, tvecs, errs = cv2.solvePnPGeneric(obj, img, K, dist, flags=cv2.SOLVEPNP_IPPE)
    # after
    n, rvecs, tvecs, errs = planarpose.solve_pnp_generic(obj, img, K, dist)

Differences from cv2.solvePnPGeneric (SOLVEPNP_IPPE / SOLVEPNP_IPPE_SQUARE):

* ``reprojectionErrors`` are planarpose's RMS: sqrt(mean over points of the squared pixel
  distance). OpenCV divides the sum of squares by 2N (one term per coordinate), so its values
  are planarpose's divided by sqrt(2).
* Bad input raises ``planarpose.PlanarPoseError`` (a ValueError) naming the problem, where
  OpenCV raises cv2.error or returns NaN poses (fronto-parallel markers centred in the image).
* 3D object points on any plane work, with either normal direction (OpenCV reflects planes
  z = c with the normal pointing away); coplanarity is checked relative to the points' spread
  (OpenCV uses an absolute 1e-3 in object units).
* Always two solutions (n = 2): when both branches coincide (the plane is tangent to a sphere
  about the camera centre) the second equals the first.
* Distortion coefficients: the same 4, 5, 8, 12 or 14 OpenCV coefficients; undistortion is
  iterated to convergence (OpenCV uses a fixed iteration count).
* The camera matrix's skew K[0,1] is honoured (OpenCV's projectPoints ignores it).
"""

from __future__ import annotations

import numpy as np

from ._api import PlanarPoseError, _dist, _f64, solve, solve_square


def _squeeze_points(a: np.ndarray, name: str, dims) -> np.ndarray:
    """Accepts OpenCV's (N, 1, k), (1, N, k) and (N, k) layouts."""
    if a.ndim == 3 and 1 in a.shape[:2]:
        a = a.reshape(-1, a.shape[2])
    if a.ndim != 2 or a.shape[1] not in dims:
        raise PlanarPoseError(f"{name} must have shape (N, {'|'.join(map(str, dims))}), got {a.shape}")
    return np.ascontiguousarray(a)


def solve_pnp_generic(objectPoints, imagePoints, cameraMatrix, distCoeffs=None, square: bool = False):
    """Like ``cv2.solvePnPGeneric(..., flags=SOLVEPNP_IPPE)`` (or ``SOLVEPNP_IPPE_SQUARE`` with
    ``square=True``): returns ``(n, rvecs, tvecs, reprojectionErrors)`` with ``n = 2``, rvecs and
    tvecs tuples of (3, 1) arrays, reprojectionErrors a (2, 1) array, best first.

    With ``square=True`` objectPoints must be a square's corners in OpenCV's order
    (-s/2, s/2, 0), (s/2, s/2, 0), (s/2, -s/2, 0), (-s/2, -s/2, 0); s is read from them.
    See the module docstring for the differences from OpenCV.
    """
    obj = _squeeze_points(_f64(objectPoints, "objectPoints"), "objectPoints", (2, 3))
    img = _squeeze_points(_f64(imagePoints, "imagePoints"), "imagePoints", (2,))
    K = _f64(cameraMatrix, "cameraMatrix")
    dist = _dist(distCoeffs, "distCoeffs")
    if square:
        if obj.shape[0] != 4 or img.shape[0] != 4:
            raise PlanarPoseError("square=True needs exactly 4 object and image points")
        side = float(np.linalg.norm(obj[1, :2] - obj[0, :2]))
        h = side / 2
        expected = np.array([[-h, h], [h, h], [h, -h], [-h, -h]])
        o2 = obj[:, :2]
        if obj.shape[1] == 3 and np.abs(obj[:, 2]).max() > 1e-9 * max(side, 1e-300):
            raise PlanarPoseError("square=True needs object points on z = 0")
        if not np.allclose(o2, expected, rtol=0, atol=1e-9 * max(side, 1e-300)):
            raise PlanarPoseError(
                "square=True needs objectPoints (-s/2, s/2, 0), (s/2, s/2, 0), (s/2, -s/2, 0), (-s/2, -s/2, 0)"
            )
        sol = solve_square(img, side, K, dist)
    else:
        sol = solve(obj, img, K, dist)
    rvecs = tuple(c.rvec.reshape(3, 1).copy() for c in sol)
    tvecs = tuple(c.t.reshape(3, 1).copy() for c in sol)
    errs = np.array([[c.rms] for c in sol])
    return 2, rvecs, tvecs, errs
