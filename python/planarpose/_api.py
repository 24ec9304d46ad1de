"""The public Python API: the Rust core's functions and types, re-exported.

Every function here is implemented in the Rust extension (``planarpose._planarpose``; typed in
``_planarpose.pyi``): it converts and validates its inputs (any real dtype, any memory layout,
OpenCV's (N, 1, k) layouts, lists), copies them before the solve, and raises
:class:`PlanarPoseError` naming the bad input. Nothing is computed in Python.
"""

from __future__ import annotations

from collections.abc import Sequence

from ._planarpose import (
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

# A Solution (and a RobustSolution) is a read-only sequence of its two Candidates.
Sequence.register(Solution)
Sequence.register(RobustSolution)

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
