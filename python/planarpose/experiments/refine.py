"""GEOMREF as section 4.5 of the paper defines it: the candidate pool here, the refinement in Rust.

"GEOMREF is used as the gold standard. This is initialised using the compared method which gives
the solution with the lowest residual error, and refined with Gauss-Newton iterations. When
sigma_M = 0 we use the ML error as the geometric cost. When sigma_M > 0 we use the symmetric
transfer error."

planarpose's own ``geomref`` pools only IPPE, HDZh and HDSt candidates and always minimises the
reprojection error, so it is reported beside this one as "GEOMREF (planarpose)". Here the pool is
every candidate returned by the compared non-iterative methods of the trial (IPPE+HO, RPP-SP,
EPnP, RPnP, HDZh+DLT); each candidate's cost and the refinement of the cheapest one come from
the core's Levenberg-Marquardt, ``planarpose.refine_pose``, on

* sigma_M = 0 (``cost="reprojection"``): the ML cost, sum over points of
  |x_i - pi(K (R u_i + t))|^2 (pixels^2);
* sigma_M > 0 (``cost="symmetric"``): the symmetric transfer error, that sum plus, for each
  image point, the distance on the plane between u_i and the back-projection of x_i, scaled by
  the ratio of the image's to the model's RMS spread so both terms are in pixels (the core's one
  definition, crates/planarpose/src/refine.rs).

In Mode 2 the IPPE+HO candidate on the other branch (the one farther in rotation from the chosen
start) is refined too, and both results are returned, like planarpose's geomref.
"""

from __future__ import annotations

import math

import numpy as np

import planarpose

#: Cap on accepted Levenberg-Marquardt steps (the core's default).
MAX_ITERATIONS = 100


def _cost_name(symmetric: bool) -> str:
    return "symmetric" if symmetric else "reprojection"


def start_cost(cand, model, image, camera_matrix, symmetric) -> float:
    """The refinement cost (pixels^2) at a candidate, inf where it is undefined (a model point on
    the camera plane)."""
    try:
        _, report = planarpose.refine_pose(
            model, image, camera_matrix, cand.R, cand.t, cost=_cost_name(symmetric), max_iterations=0
        )
    except planarpose.PlanarPoseError:
        return math.inf
    return float(report["initial_cost"])


def refine(cand, model, image, camera_matrix, symmetric):
    """The core's refinement from one candidate: a planarpose Candidate (R, t, rms in pixels);
    the candidate itself when the core refuses to refine it."""
    try:
        refined, _ = planarpose.refine_pose(
            model, image, camera_matrix, cand.R, cand.t, cost=_cost_name(symmetric), max_iterations=MAX_ITERATIONS
        )
    except planarpose.PlanarPoseError:
        return cand
    return refined


def geomref(pool, ippe_cands, model, image, camera_matrix, symmetric, mode):
    """The paper's GEOMREF on one trial. pool: every candidate of the compared methods;
    ``symmetric``: minimise the symmetric transfer error (the paper's choice when sigma_M > 0)
    instead of the ML reprojection error. Returns the refined candidates (Mode 2: also the other
    IPPE+HO branch's), or [] when no candidate has a finite cost."""
    cands = [c for c in pool if getattr(c, "in_front", True)] or list(pool)
    costs = [start_cost(c, model, image, camera_matrix, symmetric) for c in cands]
    if not cands or not np.isfinite(min(costs)):
        return []
    start = cands[int(np.argmin(costs))]
    out = [refine(start, model, image, camera_matrix, symmetric)]
    if mode == 2 and len(ippe_cands) > 1:
        far = max(ippe_cands, key=lambda c: planarpose.rotation_angle(c.R, start.R))
        out.append(refine(far, model, image, camera_matrix, symmetric))
    return out
