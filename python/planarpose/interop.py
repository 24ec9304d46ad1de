"""Drop-in replacements for OpenCV's planar pose calls: switching from OpenCV is one line.

    # before
    ok, rvec, tvec = cv2.solvePnP(obj, img, K, dist, flags=cv2.SOLVEPNP_IPPE_SQUARE)
    n, rvecs, tvecs, errs = cv2.solvePnPGeneric(obj, img, K, dist, flags=cv2.SOLVEPNP_IPPE)
    rvecs, tvecs, obj_pts = cv2.aruco.estimatePoseSingleMarkers(corners, 0.05, K, dist)  # gone in 4.7
    # after
    ok, rvec, tvec = planarpose.solve_pnp(obj, img, K, dist, flags=cv2.SOLVEPNP_IPPE_SQUARE)
    n, rvecs, tvecs, errs = planarpose.solve_pnp_generic(obj, img, K, dist, flags=cv2.SOLVEPNP_IPPE)
    rvecs, tvecs, obj_pts = planarpose.estimate_pose_single_markers(corners, 0.05, K, dist)

Inputs take OpenCV's layouts ((N, 1, k), detectMarkers' (1, 4, 2) corners and tuples of them,
float32) and a :class:`planarpose.Camera` wherever ``cameraMatrix`` goes (``distCoeffs`` None).
The outputs have cv2's types and shapes: ``retval`` int (bool for ``solve_pnp``), tuples of
(3, 1) float64 arrays, reprojection errors (n, 1).

``flags``: cv2's own constants work, read against the OpenCV imported in the process (OpenCV 5
renumbered them: SOLVEPNP_IPPE is 6 in OpenCV 4.x and 4 in 5.x); without cv2 imported, plain
integers follow OpenCV 4.x's documented values. ``planarpose.SOLVEPNP_IPPE`` and
``planarpose.SOLVEPNP_IPPE_SQUARE`` are recognised whatever OpenCV is installed. Other flags
(ITERATIVE, EPNP, SQPNP, ...) are refused: planarpose implements IPPE.

Differences from OpenCV (SOLVEPNP_IPPE / SOLVEPNP_IPPE_SQUARE):

* Reprojection errors are planarpose's RMS, sqrt(mean over points of the squared pixel
  distance). OpenCV divides the sum of squares by 2N (one term per coordinate), i.e. reports
  1/sqrt(2) of it: pass ``opencv_errors=True`` for OpenCV's definition.
* Bad input raises ``planarpose.PlanarPoseError`` (a ValueError) naming the problem, where
  OpenCV raises cv2.error or returns NaN poses (fronto-parallel markers centred in the image).
* 3D object points on any plane work, with either normal direction (OpenCV reflects planes
  z = c with the normal pointing away); coplanarity is checked relative to the points' spread
  (OpenCV uses an absolute 1e-3 in object units).
* Always two solutions (n = 2): when both branches coincide (the plane is tangent to a sphere
  about the camera centre) the second equals the first.
* Distortion: the same 4, 5, 8, 12 or 14 OpenCV coefficients; undistortion is iterated to
  convergence (OpenCV uses a fixed iteration count). The camera matrix's skew K[0,1] is
  honoured (OpenCV's projectPoints ignores it).
* ``useExtrinsicGuess`` must be False (IPPE needs no initial pose); the output placeholders
  (``rvecs``, ``tvecs``, ``rvec``, ``tvec``, ``reprojectionError``) are accepted and ignored.

AprilTag: pupil-apriltags, dt-apriltags and the apriltag C library list a tag's corners in the
reverse winding of OpenCV's order (their corner i is OpenCV's corner ``APRILTAG_CORNERS[i]``).
Taken as they are, they describe the mirror image of the tag, whose best fit is the pose of its
back side with a small RMS, 180 degrees wrong. Reorder them first:
``solve_square(det.corners[APRILTAG_CORNERS], tag_size, K)``. The pose is then the tag's in
OpenCV's marker frame; apriltag's ``pose_R`` uses a frame turned 180 degrees about y
(``pose_R = R @ diag(-1, 1, -1)``). Unlike ``estimate_tag_pose``, whose orthogonal iteration can
return reflections (det R = -1; AprilRobotics/apriltag issues #104 and #181), every rotation
planarpose returns is proper, and both candidates come with their errors.
"""

from __future__ import annotations

import sys
from typing import Any, Dict, Literal, Optional, Sequence, Tuple, Union, overload

import numpy as np
import numpy.typing as npt

from ._api import BatchSolution, Camera, PlanarPoseError, Solution, solve, solve_square, solve_square_batch
from ._api import square_object_points as _square_object_points
from ._planarpose import _as_points

F64 = npt.NDArray[np.float64]
ArrayLike = npt.ArrayLike
CameraLike = Union[Camera, npt.ArrayLike]


class PnPFlag(int):
    """A solvePnP flag that planarpose recognises by its type, whatever OpenCV is installed (its
    integer value is OpenCV 4.x's)."""

    name: str

    def __new__(cls, value: int, name: str) -> PnPFlag:
        flag = super().__new__(cls, value)
        flag.name = name
        return flag

    def __repr__(self) -> str:
        return f"planarpose.{self.name}"


#: ``cv::SOLVEPNP_IPPE`` (OpenCV 4.x's value 6; recognised by type under OpenCV 5 too).
SOLVEPNP_IPPE = PnPFlag(6, "SOLVEPNP_IPPE")
#: ``cv::SOLVEPNP_IPPE_SQUARE`` (OpenCV 4.x's value 7; recognised by type under OpenCV 5 too).
SOLVEPNP_IPPE_SQUARE = PnPFlag(7, "SOLVEPNP_IPPE_SQUARE")

#: Index AprilTag corners (pupil-apriltags / dt-apriltags ``detection.corners``) with this to put
#: them in OpenCV's SOLVEPNP_IPPE_SQUARE / ArUco order.
APRILTAG_CORNERS = [1, 0, 3, 2]

#: cv::SolvePnPMethod in OpenCV 4.x's documentation, for integers given without cv2 imported.
OPENCV4_FLAGS: Dict[int, str] = {
    0: "SOLVEPNP_ITERATIVE",
    1: "SOLVEPNP_EPNP",
    2: "SOLVEPNP_P3P",
    3: "SOLVEPNP_DLS",
    4: "SOLVEPNP_UPNP",
    5: "SOLVEPNP_AP3P",
    6: "SOLVEPNP_IPPE",
    7: "SOLVEPNP_IPPE_SQUARE",
    8: "SOLVEPNP_SQPNP",
}


def _flag_table() -> Tuple[Dict[int, str], str]:
    """The integer → name table of the OpenCV imported in this process (without importing it),
    else OpenCV 4.x's documented one; and where it came from."""
    cv2: Any = sys.modules.get("cv2")
    if cv2 is not None and hasattr(cv2, "SOLVEPNP_IPPE"):
        table = {
            int(getattr(cv2, name)): name
            for name in dir(cv2)
            if name.startswith("SOLVEPNP_") and name != "SOLVEPNP_MAX_COUNT"
        }
        return table, f"the imported OpenCV {getattr(cv2, '__version__', '')}".rstrip()
    return OPENCV4_FLAGS, "OpenCV 4.x's numbering (cv2 is not imported)"


def _is_square(flags: object) -> bool:
    """True for SOLVEPNP_IPPE_SQUARE, False for SOLVEPNP_IPPE; any other flag is refused."""
    if isinstance(flags, PnPFlag):
        name = flags.name
    elif isinstance(flags, (int, np.integer)) and not isinstance(flags, (bool, np.bool_)):
        table, source = _flag_table()
        name = table.get(int(flags), "")
        if name not in ("SOLVEPNP_IPPE", "SOLVEPNP_IPPE_SQUARE"):
            what = name or "not a solvePnP flag"
            raise PlanarPoseError(
                f"flags={int(flags)} is {what} in {source}: planarpose solves SOLVEPNP_IPPE and "
                "SOLVEPNP_IPPE_SQUARE only (use OpenCV for the other methods)"
            )
    else:
        raise PlanarPoseError(f"flags must be an OpenCV solvePnP flag (an integer), got {flags!r}")
    return name == "SOLVEPNP_IPPE_SQUARE"


def _check_no_guess(use_extrinsic_guess: object) -> None:
    if use_extrinsic_guess is not False and not (
        isinstance(use_extrinsic_guess, (bool, np.bool_)) and not use_extrinsic_guess
    ):
        raise PlanarPoseError(
            f"useExtrinsicGuess must be False (IPPE needs no initial pose), got {use_extrinsic_guess!r}"
        )


def _square_side(object_points: ArrayLike) -> float:
    """The side of the square whose corners ``object_points`` are, in OpenCV's order."""
    obj = _as_points(object_points, "objectPoints", [2, 3])
    if obj.shape[0] != 4:
        raise PlanarPoseError(f"SOLVEPNP_IPPE_SQUARE needs 4 object points, got {obj.shape[0]}")
    side = float(np.linalg.norm(obj[1, :2] - obj[0, :2]))
    expected = _square_object_points(side)[:, : obj.shape[1]] if side > 0 and np.isfinite(side) else None
    if expected is None or not np.allclose(obj, expected, rtol=0, atol=1e-9 * side):
        raise PlanarPoseError(
            "SOLVEPNP_IPPE_SQUARE needs objectPoints (-s/2, s/2, 0), (s/2, s/2, 0), (s/2, -s/2, 0), "
            "(-s/2, -s/2, 0) in this order"
        )
    return side


def _solution(
    object_points: ArrayLike,
    image_points: ArrayLike,
    camera_matrix: CameraLike,
    dist_coeffs: Optional[ArrayLike],
    flags: object,
) -> Solution:
    if _is_square(flags):
        return solve_square(image_points, _square_side(object_points), camera_matrix, dist_coeffs)
    return solve(object_points, image_points, camera_matrix, dist_coeffs)


def _flag(value: object, name: str) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise PlanarPoseError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def solve_pnp_generic(
    objectPoints: ArrayLike,
    imagePoints: ArrayLike,
    cameraMatrix: CameraLike,
    distCoeffs: Optional[ArrayLike] = None,
    rvecs: object = None,
    tvecs: object = None,
    useExtrinsicGuess: bool = False,
    flags: int = SOLVEPNP_IPPE,
    rvec: object = None,
    tvec: object = None,
    reprojectionError: object = None,
    *,
    opencv_errors: bool = False,
) -> Tuple[int, Tuple[F64, F64], Tuple[F64, F64], F64]:
    """Like ``cv2.solvePnPGeneric(..., flags=SOLVEPNP_IPPE or SOLVEPNP_IPPE_SQUARE)``.

    Returns ``(2, rvecs, tvecs, reprojectionError)``: rvecs and tvecs tuples of two (3, 1)
    float64 arrays, best first; reprojectionError (2, 1) RMS in pixels (OpenCV's sqrt(Σ/2N)
    with ``opencv_errors=True``). With SOLVEPNP_IPPE_SQUARE, objectPoints must be a square's
    corners in OpenCV's order (its side is read from them). See the module docstring.
    """
    _check_no_guess(useExtrinsicGuess)
    scale = 1 / np.sqrt(2) if _flag(opencv_errors, "opencv_errors") else 1.0
    sol = _solution(objectPoints, imagePoints, cameraMatrix, distCoeffs, flags)
    a, b = sol[0], sol[1]
    errors = np.array([[a.rms * scale], [b.rms * scale]])
    return 2, (a.rvec.reshape(3, 1), b.rvec.reshape(3, 1)), (a.t.reshape(3, 1), b.t.reshape(3, 1)), errors


def solve_pnp(
    objectPoints: ArrayLike,
    imagePoints: ArrayLike,
    cameraMatrix: CameraLike,
    distCoeffs: Optional[ArrayLike] = None,
    rvec: object = None,
    tvec: object = None,
    useExtrinsicGuess: bool = False,
    flags: int = SOLVEPNP_IPPE,
) -> Tuple[bool, F64, F64]:
    """Like ``cv2.solvePnP(..., flags=SOLVEPNP_IPPE or SOLVEPNP_IPPE_SQUARE)``: ``(True, rvec,
    tvec)`` with (3, 1) float64 arrays, the best (lowest RMS) of the two IPPE candidates.

    Failure raises PlanarPoseError naming the problem (OpenCV returns False or NaN poses).
    :func:`planarpose.solve` gives both candidates and the ambiguity.
    """
    _check_no_guess(useExtrinsicGuess)
    best = _solution(objectPoints, imagePoints, cameraMatrix, distCoeffs, flags).best
    return True, best.rvec.reshape(3, 1), best.t.reshape(3, 1)


@overload
def estimate_pose_single_markers(
    corners: Union[ArrayLike, Sequence[ArrayLike]],
    markerLength: float,
    cameraMatrix: CameraLike,
    distCoeffs: Optional[ArrayLike] = ...,
    rvecs: object = ...,
    tvecs: object = ...,
    *,
    return_all: Literal[False] = ...,
) -> Tuple[F64, F64, F64]: ...
@overload
def estimate_pose_single_markers(
    corners: Union[ArrayLike, Sequence[ArrayLike]],
    markerLength: float,
    cameraMatrix: CameraLike,
    distCoeffs: Optional[ArrayLike] = ...,
    rvecs: object = ...,
    tvecs: object = ...,
    *,
    return_all: Literal[True],
) -> Tuple[F64, F64, F64, BatchSolution]: ...
def estimate_pose_single_markers(
    corners: Union[ArrayLike, Sequence[ArrayLike]],
    markerLength: float,
    cameraMatrix: CameraLike,
    distCoeffs: Optional[ArrayLike] = None,
    rvecs: object = None,
    tvecs: object = None,
    *,
    return_all: bool = False,
) -> Union[Tuple[F64, F64, F64], Tuple[F64, F64, F64, BatchSolution]]:
    """The drop-in for ``cv2.aruco.estimatePoseSingleMarkers`` (removed in OpenCV 4.7).

    ``corners``: what ``ArucoDetector.detectMarkers`` returns (a tuple of (1, 4, 2) arrays), or
    an (M, 4, 2) array, pixels. Returns ``(rvecs (M, 1, 3), tvecs (M, 1, 3), obj_points
    (4, 1, 3))`` as OpenCV did, the best IPPE candidate of each marker (float64). With
    ``return_all=True`` a fourth item, the :class:`BatchSolution`, has both candidates of every
    marker, their RMS errors and the ambiguity. A marker that cannot be posed raises
    PlanarPoseError naming its index.
    """
    all_candidates = _flag(return_all, "return_all")
    batch = solve_square_batch(corners, markerLength, cameraMatrix, distCoeffs)
    obj = _square_object_points(markerLength).reshape(4, 1, 3)
    failed = np.flatnonzero(~batch.ok)
    if failed.size:
        i = int(failed[0])
        raise PlanarPoseError(f"corners[{i}] cannot be posed: {batch.reasons[i]}")
    best_rvecs = batch.rvec[:, 0].reshape(-1, 1, 3).copy()
    best_tvecs = batch.t[:, 0].reshape(-1, 1, 3).copy()
    if all_candidates:
        return best_rvecs, best_tvecs, obj, batch
    return best_rvecs, best_tvecs, obj


__all__ = [
    "APRILTAG_CORNERS",
    "OPENCV4_FLAGS",
    "SOLVEPNP_IPPE",
    "SOLVEPNP_IPPE_SQUARE",
    "PnPFlag",
    "estimate_pose_single_markers",
    "solve_pnp",
    "solve_pnp_generic",
]
