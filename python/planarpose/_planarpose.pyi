"""Type stubs of the Rust extension ``planarpose._planarpose``, whose functions and classes are
the public API (re-exported by ``planarpose``). Array arguments accept anything numpy converts
to a real array (lists, any real dtype, any memory layout) and OpenCV's (N, 1, k) layouts."""

from typing import Any, Dict, Iterator, List, Optional, Sequence, Tuple, Union, final

import numpy as np
import numpy.typing as npt

_F64 = npt.NDArray[np.float64]
_Bools = npt.NDArray[np.bool_]
#: Anything numpy converts to a real array.
_ArrayLike = npt.ArrayLike
__all__ = [
    "BatchSolution",
    "Camera",
    "Candidate",
    "FilterOutput",
    "NoConsensusError",
    "PlanarPoseError",
    "PoseFilter",
    "RobustSolution",
    "Solution",
    "_as_points",
    "affine_fit",
    "estimate",
    "homography",
    "homography_transfer_error",
    "ippe",
    "methods",
    "p3p",
    "refine_pose",
    "rodrigues",
    "rotation_angle",
    "rotation_to_rvec",
    "solve",
    "solve_batch",
    "solve_normalized",
    "solve_ransac",
    "solve_square",
    "solve_square_batch",
    "solve_square_normalized",
    "square_object_points",
]

#: A (3, 3) intrinsic matrix, or a Camera (then the distortion argument must be None).
_CameraLike = Union[Camera, _ArrayLike]

class PlanarPoseError(ValueError):
    """Bad input (the message names it), or a pose that cannot be computed."""

class NoConsensusError(PlanarPoseError):
    """solve_ransac found no model with enough inliers (too many outliers, or the threshold is
    too small)."""

@final
class Candidate:
    """One pose hypothesis: X_cam = R @ X_obj + t."""

    @property
    def R(self) -> _F64:
        """(3, 3) rotation matrix, proper (det +1)."""
    @property
    def t(self) -> _F64:
        """(3,) translation, in the units of the object points."""
    @property
    def rvec(self) -> _F64:
        """(3,) Rodrigues vector (axis * angle, radians), correct at 180 degrees."""
    @property
    def rms(self) -> float:
        """RMS reprojection error sqrt(mean_i |proj_i - obs_i|^2): pixels for pixel input,
        normalised image units for the *_normalized functions."""
    @property
    def in_front(self) -> bool:
        """True when every object point is in front of the camera (z > 0)."""
    @property
    def T(self) -> _F64:
        """(4, 4) homogeneous object-to-camera transform."""
    @property
    def covariance(self) -> Optional[_F64]:
        """(6, 6) first-order covariance over (rvec, t) (radians^2, object units^2), centred on
        this pose; None unless solved with covariance=True."""
    def covariance_ros(self) -> Dict[str, _F64]:
        """ROS geometry_msgs/PoseWithCovariance layout: position (3,) = t, orientation (4,)
        quaternion (x, y, z, w) with w >= 0, rpy (3,) fixed-axis roll, pitch, yaw of
        R = Rz(yaw) Ry(pitch) Rx(roll), covariance (6, 6) over (x, y, z, roll, pitch, yaw)
        (.ravel() is the message's row-major float64[36]). Raises PlanarPoseError without a
        covariance or at pitch +-90 degrees."""
    def to_dict(self) -> Dict[str, Any]: ...

@final
class Solution:
    """The two IPPE candidates, best (lowest RMS) first."""

    def __len__(self) -> int: ...
    def __getitem__(self, key: int, /) -> Candidate: ...
    def __iter__(self) -> Iterator[Candidate]: ...
    @property
    def best(self) -> Candidate: ...
    @property
    def ambiguity(self) -> float:
        """rms of the second candidate / rms of the first (>= 1; near 1: ambiguous)."""
    @property
    def plane_deviation(self) -> float:
        """Largest distance of (N, 3) object points from their fitted plane, relative to their
        RMS in-plane spread (0 for (N, 2) points); at most the solve's plane_tolerance."""
    def to_dict(self) -> Dict[str, Any]: ...

@final
class BatchSolution:
    """Results of a batch of M problems as read-only arrays, both candidates each, best first."""

    def __len__(self) -> int: ...
    @property
    def R(self) -> _F64:
        """(M, 2, 3, 3) rotations."""
    @property
    def t(self) -> _F64:
        """(M, 2, 3) translations."""
    @property
    def rvec(self) -> _F64:
        """(M, 2, 3) Rodrigues vectors."""
    @property
    def rms(self) -> _F64:
        """(M, 2) RMS reprojection errors, pixels (NaN for failed items)."""
    @property
    def in_front(self) -> _Bools:
        """(M, 2) in-front flags."""
    @property
    def ok(self) -> _Bools:
        """(M,) True for solved items."""
    @property
    def ambiguity(self) -> _F64:
        """(M,) rms2 / rms1 (NaN for failed items)."""
    @property
    def plane_deviation(self) -> _F64:
        """(M,) each item's Solution.plane_deviation (NaN for failed items)."""
    @property
    def covariance(self) -> Optional[_F64]:
        """(M, 2, 6, 6) covariances over (rvec, t) (NaN for failed items), or None without
        covariance=True."""
    @property
    def reasons(self) -> List[Optional[str]]:
        """None for solved items, the error message for failed ones."""
    def solution(self, i: int) -> Solution: ...

@final
class RobustSolution:
    """solve_ransac's result: the final model's two candidates (best first, RMS over the
    inliers, pixels), as a sequence like Solution, and its consensus."""

    def __len__(self) -> int: ...
    def __getitem__(self, key: int, /) -> Candidate: ...
    def __iter__(self) -> Iterator[Candidate]: ...
    @property
    def solution(self) -> Solution: ...
    @property
    def best(self) -> Candidate: ...
    @property
    def ambiguity(self) -> float:
        """rms of the second candidate / rms of the first, over the inliers (>= 1)."""
    @property
    def inliers(self) -> _Bools:
        """(N,) read-only: correspondence i reprojects within the threshold."""
    @property
    def num_inliers(self) -> int: ...
    @property
    def inlier_ratio(self) -> float:
        """num_inliers / N."""
    @property
    def iterations(self) -> int:
        """Minimal samples drawn (the stopping rule's count)."""
    def to_dict(self) -> Dict[str, Any]: ...

@final
class FilterOutput:
    """PoseFilter.update's answer: the filtered pose, its covariance and what happened."""

    @property
    def R(self) -> _F64:
        """(3, 3) filtered rotation."""
    @property
    def t(self) -> _F64:
        """(3,) filtered translation."""
    @property
    def rvec(self) -> _F64:
        """(3,) filtered rotation vector, radians."""
    @property
    def covariance(self) -> _F64:
        """(6, 6) covariance of the filtered pose over (rvec, t)."""
    @property
    def mahalanobis2(self) -> float:
        """Squared Mahalanobis distance of the frame to the prediction (6 dof; 0 at a start)."""
    @property
    def status(self) -> str:
        """One of "started", "fused", "rejected" (not fused) or "restarted"."""

@final
class PoseFilter:
    """Constant-velocity error-state Kalman filter on SO(3) x R^3 fusing per-frame poses with
    their (6, 6) covariances over (rvec, t), with a chi-square(6) gate."""

    def __new__(
        cls,
        *,
        angular_acceleration: Optional[float] = 0.3,
        linear_acceleration: Optional[float] = 0.15,
        gate_probability: Optional[float] = 0.999,
        restart_after_rejections: Optional[int] = 1,
        initial_angular_velocity: Optional[float] = 3.141592653589793,
        initial_linear_velocity: Optional[float] = 2.0,
    ) -> PoseFilter: ...
    def predict(self, dt: float) -> None:
        """Propagates the state by dt seconds at constant velocity."""
    def update(self, rotation: _ArrayLike, t: _ArrayLike, covariance: _ArrayLike) -> FilterOutput:
        """Fuses a pose ((3, 3) R or (3,) rvec, (3,) t) with its (6, 6) covariance."""
    def reset(self) -> None: ...
    @property
    def is_started(self) -> bool: ...
    @property
    def gate(self) -> float:
        """The chi-square(6) bound on the squared Mahalanobis distance."""
    def estimate(self) -> Optional[Tuple[_F64, _F64, _F64]]:
        """(R (3, 3), t (3,), covariance (6, 6)) of the current estimate, or None."""
    def velocity(self) -> Optional[Tuple[_F64, _F64]]:
        """(omega (3,) rad/s, v (3,) units/s), or None."""

@final
class Camera:
    """A calibrated camera validated once: K, distortion model and coefficients, image size."""

    def __new__(
        cls,
        K: _ArrayLike,
        dist: Optional[_ArrayLike] = None,
        *,
        image_size: Optional[Tuple[int, int]] = None,
        model: Optional[str] = "opencv",
    ) -> Camera: ...
    @property
    def K(self) -> _F64:
        """(3, 3) intrinsic matrix, pixels."""
    @property
    def dist(self) -> _F64:
        """The distortion coefficients as given (empty when there are none)."""
    @property
    def model(self) -> str:
        """The projection model: "opencv" or "fisheye"."""
    @property
    def image_size(self) -> Optional[Tuple[int, int]]:
        """(width, height) in pixels, or None."""
    def normalize(self, pixels: _ArrayLike) -> _F64:
        """(N, 2) pixels -> (N, 2) undistorted normalised coordinates."""
    def project(self, points_cam: _ArrayLike) -> _F64:
        """(N, 3) camera-frame points -> (N, 2) pixels."""
    def distort(self, normalized: _ArrayLike) -> _F64:
        """(N, 2) undistorted -> distorted normalised coordinates."""
    def undistort(self, distorted: _ArrayLike) -> _F64:
        """(N, 2) distorted -> undistorted normalised coordinates."""
    def project_points(self, object_points: _ArrayLike, rotation: _ArrayLike, t: _ArrayLike) -> _F64:
        """(N, 2) pixels of object points under (R or rvec, t)."""
    def __iter__(self) -> Iterator[_F64]:
        """``K, dist = camera`` for an OpenCV-model camera (a fisheye camera raises)."""
    def __eq__(self, value: object, /) -> bool: ...
    def __hash__(self) -> int: ...
    def __getnewargs_ex__(self) -> Tuple[Tuple[_F64, _F64], Dict[str, Any]]: ...

def solve(
    object_points: _ArrayLike,
    image_points: _ArrayLike,
    camera_matrix: _CameraLike,
    dist_coeffs: Optional[_ArrayLike] = None,
    *,
    homography: str = "ho",
    u0: Optional[_ArrayLike] = None,
    refine: bool = False,
    covariance: bool = False,
    sigma_px: Optional[float] = None,
    plane_tolerance: float = 0.001,
) -> Solution: ...
def solve_normalized(
    object_points: _ArrayLike,
    normalized_points: _ArrayLike,
    *,
    homography: str = "ho",
    u0: Optional[_ArrayLike] = None,
    refine: bool = False,
    plane_tolerance: float = 0.001,
) -> Solution: ...
def solve_square(
    corners: _ArrayLike,
    side_length: float,
    camera_matrix: _CameraLike,
    dist_coeffs: Optional[_ArrayLike] = None,
    *,
    refine: bool = False,
    covariance: bool = False,
    sigma_px: Optional[float] = None,
) -> Solution: ...
def solve_square_normalized(corners: _ArrayLike, side_length: float) -> Solution: ...
def refine_pose(
    object_points: _ArrayLike,
    image_points: _ArrayLike,
    camera: Optional[_CameraLike],
    rotation: _ArrayLike,
    t: _ArrayLike,
    *,
    dist_coeffs: Optional[_ArrayLike] = None,
    cost: str = "reprojection",
    max_iterations: int = 100,
    plane_tolerance: float = 0.001,
) -> Tuple[Candidate, Dict[str, Any]]: ...
def solve_batch(
    object_points: _ArrayLike,
    image_points: _ArrayLike,
    camera_matrix: Union[_CameraLike, Sequence[Camera]],
    dist_coeffs: Optional[_ArrayLike] = None,
    *,
    homography: str = "ho",
    refine: bool = False,
    covariance: bool = False,
    sigma_px: Optional[float] = None,
    plane_tolerance: float = 0.001,
) -> BatchSolution: ...
def solve_square_batch(
    corners: Union[_ArrayLike, Sequence[_ArrayLike]],
    side_length: float,
    camera_matrix: Union[_CameraLike, Sequence[Camera]],
    dist_coeffs: Optional[_ArrayLike] = None,
    *,
    refine: bool = False,
    covariance: bool = False,
    sigma_px: Optional[float] = None,
) -> BatchSolution: ...
def solve_ransac(
    object_points: _ArrayLike,
    image_points: _ArrayLike,
    camera_matrix: _CameraLike,
    dist_coeffs: Optional[_ArrayLike] = None,
    *,
    threshold: float = 2.0,
    confidence: float = 0.9999,
    max_iterations: int = 10000,
    seed: int = 0,
    quality: Optional[_ArrayLike] = None,
    refine: bool = True,
    min_inliers: int = 5,
    covariance: bool = False,
    sigma_px: Optional[float] = None,
    plane_tolerance: float = 0.001,
) -> RobustSolution: ...
def estimate(
    method: str,
    object_points: _ArrayLike,
    image_points: _ArrayLike,
    camera_matrix: Optional[_CameraLike] = None,
    dist_coeffs: Optional[_ArrayLike] = None,
    **options: Any,
) -> List[Candidate]: ...
def methods() -> List[Dict[str, Any]]: ...
def homography(model_points: _ArrayLike, image_points: _ArrayLike, method: str = "ho") -> _F64: ...
def homography_transfer_error(H: _ArrayLike, model_points: _ArrayLike, image_points: _ArrayLike) -> float:
    """Sum of squared transfer errors |pi(H [u, 1]) - q|^2 (image units squared; inf when a
    point maps to infinity)."""

def affine_fit(model_points: _ArrayLike, image_points: _ArrayLike) -> Tuple[_F64, float]:
    """Least-squares affine map (2, 3) of (N, 2) model points onto (N, 2) image points, N >= 3,
    and its sum of squared residuals (image units squared)."""

def ippe(v: _ArrayLike, J: _ArrayLike) -> Tuple[float, _F64, _F64]: ...
def p3p(object_points: _ArrayLike, normalized_points: _ArrayLike) -> List[Candidate]: ...
def rodrigues(rvec: _ArrayLike) -> _F64: ...
def rotation_to_rvec(R: _ArrayLike) -> _F64: ...
def rotation_angle(Ra: _ArrayLike, Rb: _ArrayLike) -> Union[float, _F64]: ...
def square_object_points(side_length: float) -> _F64: ...
def _as_points(obj: object, name: str, dims: List[int]) -> _F64: ...
