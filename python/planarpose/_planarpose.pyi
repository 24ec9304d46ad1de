"""Type stubs of the Rust extension ``planarpose._planarpose``, whose functions and classes are
the public API (re-exported by ``planarpose``). Array arguments accept anything numpy converts
to a real array (lists, any real dtype, any memory layout) and OpenCV's (N, 1, k) layouts."""

from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

F64 = npt.NDArray[np.float64]
Bools = npt.NDArray[np.bool_]
#: Anything numpy converts to a real array.
ArrayLike = npt.ArrayLike
#: A (3, 3) intrinsic matrix, or a Camera (then the distortion argument must be None).
CameraLike = Union[Camera, ArrayLike]

class PlanarPoseError(ValueError):
    """Bad input (the message names it), or a pose that cannot be computed."""

class Candidate:
    """One pose hypothesis: X_cam = R @ X_obj + t."""

    @property
    def R(self) -> F64:
        """(3, 3) rotation matrix, proper (det +1)."""
    @property
    def t(self) -> F64:
        """(3,) translation, in the units of the object points."""
    @property
    def rvec(self) -> F64:
        """(3,) Rodrigues vector (axis * angle, radians), correct at 180 degrees."""
    @property
    def rms(self) -> float:
        """RMS reprojection error sqrt(mean_i |proj_i - obs_i|^2): pixels for pixel input,
        normalised image units for the *_normalized functions."""
    @property
    def in_front(self) -> bool:
        """True when every object point is in front of the camera (z > 0)."""
    @property
    def T(self) -> F64:
        """(4, 4) homogeneous object-to-camera transform."""
    def to_dict(self) -> Dict[str, Any]: ...

class Solution:
    """The two IPPE candidates, best (lowest RMS) first."""

    def __len__(self) -> int: ...
    def __getitem__(self, i: int) -> Candidate: ...
    @property
    def best(self) -> Candidate: ...
    @property
    def ambiguity(self) -> float:
        """rms of the second candidate / rms of the first (>= 1; near 1: ambiguous)."""
    def to_dict(self) -> Dict[str, Any]: ...

class BatchSolution:
    """Results of a batch of M problems as read-only arrays, both candidates each, best first."""

    def __len__(self) -> int: ...
    @property
    def R(self) -> F64:
        """(M, 2, 3, 3) rotations."""
    @property
    def t(self) -> F64:
        """(M, 2, 3) translations."""
    @property
    def rvec(self) -> F64:
        """(M, 2, 3) Rodrigues vectors."""
    @property
    def rms(self) -> F64:
        """(M, 2) RMS reprojection errors, pixels (NaN for failed items)."""
    @property
    def in_front(self) -> Bools:
        """(M, 2) in-front flags."""
    @property
    def ok(self) -> Bools:
        """(M,) True for solved items."""
    @property
    def ambiguity(self) -> F64:
        """(M,) rms2 / rms1 (NaN for failed items)."""
    @property
    def reasons(self) -> List[Optional[str]]:
        """None for solved items, the error message for failed ones."""
    def solution(self, i: int) -> Solution: ...

class Camera:
    """A calibrated camera validated once: K, distortion model and coefficients, image size."""

    def __init__(
        self,
        K: ArrayLike,
        dist: Optional[ArrayLike] = None,
        *,
        image_size: Optional[Tuple[int, int]] = None,
        model: Optional[str] = "opencv",
    ) -> None: ...
    @property
    def K(self) -> F64:
        """(3, 3) intrinsic matrix, pixels."""
    @property
    def dist(self) -> F64:
        """The distortion coefficients as given (empty when there are none)."""
    @property
    def model(self) -> str:
        """The projection model: "opencv"."""
    @property
    def image_size(self) -> Optional[Tuple[int, int]]:
        """(width, height) in pixels, or None."""
    def normalize(self, pixels: ArrayLike) -> F64:
        """(N, 2) pixels -> (N, 2) undistorted normalised coordinates."""
    def project(self, points_cam: ArrayLike) -> F64:
        """(N, 3) camera-frame points -> (N, 2) pixels."""
    def distort(self, normalized: ArrayLike) -> F64:
        """(N, 2) undistorted -> distorted normalised coordinates."""
    def undistort(self, distorted: ArrayLike) -> F64:
        """(N, 2) distorted -> undistorted normalised coordinates."""
    def project_points(self, object_points: ArrayLike, rotation: ArrayLike, t: ArrayLike) -> F64:
        """(N, 2) pixels of object points under (R or rvec, t)."""
    def __eq__(self, other: object) -> bool: ...
    def __hash__(self) -> int: ...
    def __getnewargs_ex__(self) -> Tuple[Tuple[F64, F64], Dict[str, Any]]: ...

def solve(
    object_points: ArrayLike,
    image_points: ArrayLike,
    camera_matrix: CameraLike,
    dist_coeffs: Optional[ArrayLike] = None,
    *,
    homography: str = "ho",
    u0: Optional[ArrayLike] = None,
    refine: bool = False,
) -> Solution: ...
def solve_normalized(
    object_points: ArrayLike,
    normalized_points: ArrayLike,
    *,
    homography: str = "ho",
    u0: Optional[ArrayLike] = None,
    refine: bool = False,
) -> Solution: ...
def solve_square(
    corners: ArrayLike,
    side_length: float,
    camera_matrix: CameraLike,
    dist_coeffs: Optional[ArrayLike] = None,
    *,
    refine: bool = False,
) -> Solution: ...
def solve_square_normalized(corners: ArrayLike, side_length: float) -> Solution: ...
def refine_pose(
    object_points: ArrayLike,
    image_points: ArrayLike,
    camera: Optional[CameraLike],
    rotation: ArrayLike,
    t: ArrayLike,
    *,
    dist_coeffs: Optional[ArrayLike] = None,
    cost: str = "reprojection",
    max_iterations: int = 100,
) -> Tuple[Candidate, Dict[str, Any]]: ...
def solve_batch(
    object_points: ArrayLike,
    image_points: ArrayLike,
    camera_matrix: CameraLike,
    dist_coeffs: Optional[ArrayLike] = None,
    *,
    homography: str = "ho",
) -> BatchSolution: ...
def solve_square_batch(
    corners: Union[ArrayLike, Sequence[ArrayLike]],
    side_length: float,
    camera_matrix: CameraLike,
    dist_coeffs: Optional[ArrayLike] = None,
) -> BatchSolution: ...
def estimate(
    method: str,
    object_points: ArrayLike,
    image_points: ArrayLike,
    camera_matrix: Optional[CameraLike] = None,
    dist_coeffs: Optional[ArrayLike] = None,
    **options: Any,
) -> List[Candidate]: ...
def methods() -> List[Dict[str, Any]]: ...
def homography(model_points: ArrayLike, image_points: ArrayLike, method: str = "ho") -> F64: ...
def ippe(v: ArrayLike, J: ArrayLike) -> Tuple[float, F64, F64]: ...
def p3p(object_points: ArrayLike, normalized_points: ArrayLike) -> List[Candidate]: ...
def rodrigues(rvec: ArrayLike) -> F64: ...
def rotation_to_rvec(R: ArrayLike) -> F64: ...
def rotation_angle(Ra: ArrayLike, Rb: ArrayLike) -> Union[float, F64]: ...
def square_object_points(side_length: float) -> F64: ...
def _as_points(obj: object, name: str, dims: List[int]) -> F64: ...
