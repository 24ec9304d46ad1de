"""planarpose: exact, fast planar pose estimation.

IPPE — "Infinitesimal Plane-based Pose Estimation", T. Collins and A. Bartoli, IJCV 2014 —
in Rust, with both pose candidates and honest reprojection errors.

Conventions: a pose maps object to camera coordinates, ``X_cam = R @ X_obj + t``, camera x
right, y down, z forward (OpenCV's). RMS reprojection error is
``sqrt(mean_i |projected_i - observed_i|^2)`` in pixels. Square-marker corners come in OpenCV's
SOLVEPNP_IPPE_SQUARE order: (-s/2, s/2, 0), (s/2, s/2, 0), (s/2, -s/2, 0), (-s/2, -s/2, 0).

Quick start::

    import numpy as np, planarpose
    camera = planarpose.Camera(K, dist)                        # validated once, reusable
    sol = planarpose.solve_square(corners, 0.05, camera)       # corners: (4, 2) pixels
    sol.best.R, sol.best.t, sol.best.rms, sol.ambiguity
"""

from ._api import (
    BatchSolution,
    Camera,
    Candidate,
    FilterOutput,
    NoConsensusError,
    PlanarPoseError,
    PoseFilter,
    RobustSolution,
    Solution,
    affine_fit,
    estimate,
    homography,
    homography_transfer_error,
    ippe,
    methods,
    p3p,
    refine_pose,
    rodrigues,
    rotation_angle,
    rotation_to_rvec,
    solve,
    solve_batch,
    solve_normalized,
    solve_ransac,
    solve_square,
    solve_square_batch,
    solve_square_normalized,
    square_object_points,
)
from .camera_io import load_camera
from .interop import (
    APRILTAG_CORNERS,
    SOLVEPNP_IPPE,
    SOLVEPNP_IPPE_SQUARE,
    estimate_pose_single_markers,
    solve_pnp,
    solve_pnp_generic,
)

__version__ = "0.1.0"

__all__ = [
    "APRILTAG_CORNERS",
    "SOLVEPNP_IPPE",
    "SOLVEPNP_IPPE_SQUARE",
    "BatchSolution",
    "Camera",
    "Candidate",
    "FilterOutput",
    "NoConsensusError",
    "PlanarPoseError",
    "PoseFilter",
    "RobustSolution",
    "Solution",
    "affine_fit",
    "estimate",
    "estimate_pose_single_markers",
    "homography",
    "homography_transfer_error",
    "ippe",
    "load_camera",
    "methods",
    "p3p",
    "refine_pose",
    "rodrigues",
    "rotation_angle",
    "rotation_to_rvec",
    "solve",
    "solve_batch",
    "solve_normalized",
    "solve_pnp",
    "solve_pnp_generic",
    "solve_ransac",
    "solve_square",
    "solve_square_batch",
    "solve_square_normalized",
    "square_object_points",
]
