"""Type stubs of the Rust extension (planarpose._planarpose). The public API is re-exported by
``planarpose``; the raw functions here take C-contiguous float64 arrays (the Python layer
converts) and are not meant to be called directly."""

from typing import Iterator, List, Optional, Tuple

import numpy as np
import numpy.typing as npt

F64 = npt.NDArray[np.float64]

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
    def to_dict(self) -> dict: ...

class Solution:
    """The two IPPE candidates, best (lowest RMS) first."""

    def __len__(self) -> int: ...
    def __getitem__(self, i: int) -> Candidate: ...
    def __iter__(self) -> Iterator[Candidate]: ...
    @property
    def best(self) -> Candidate: ...
    @property
    def ambiguity(self) -> float:
        """rms of the second candidate / rms of the first (>= 1; near 1: ambiguous)."""
    def to_dict(self) -> dict: ...

def solve(
    object_points: F64,
    image_points: F64,
    camera_matrix: F64,
    dist_coeffs: Optional[F64] = ...,
    homography: str = ...,
    u0: Optional[F64] = ...,
    refine: bool = ...,
) -> Solution: ...
def solve_normalized(
    object_points: F64, normalized_points: F64, homography: str = ..., u0: Optional[F64] = ..., refine: bool = ...
) -> Solution: ...
def solve_square(
    corners: F64, side_length: float, camera_matrix: F64, dist_coeffs: Optional[F64] = ..., refine: bool = ...
) -> Solution: ...
def solve_square_normalized(corners: F64, side_length: float) -> Solution: ...
def solve_batch(
    object_points: F64, image_points: F64, camera_matrix: F64, dist_coeffs: Optional[F64] = ..., homography: str = ...
) -> Tuple[F64, npt.NDArray[np.bool_], npt.NDArray[np.uint64], List[str]]: ...
def solve_square_batch(
    corners: F64, side_length: float, camera_matrix: F64, dist_coeffs: Optional[F64] = ...
) -> Tuple[F64, npt.NDArray[np.bool_], npt.NDArray[np.uint64], List[str]]: ...
def ippe(v: F64, jacobian: F64) -> Tuple[float, F64, F64]: ...
def homography(model_points: F64, image_points: F64, method: str = ...) -> F64: ...
def methods_info() -> List[dict]: ...
def estimate(
    method: str,
    object_points: F64,
    image_points: F64,
    camera_matrix: Optional[F64] = ...,
    dist_coeffs: Optional[F64] = ...,
    homography: str = ...,
    seed: int = ...,
    max_iterations: int = ...,
    u0: Optional[F64] = ...,
) -> List[Candidate]: ...
def solution_from_packed(packed: F64) -> Solution: ...
