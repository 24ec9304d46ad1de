"""Calling the compared methods through ``planarpose.estimate`` and scoring them (Mode 1 / 2)."""

from __future__ import annotations

import math

import numpy as np

import planarpose

from .metrics import rotation_error_deg, translation_error_pct

#: Largest number of candidates counted per trial (planarpose's methods return at most 8).
MAX_COUNTED_SOLUTIONS = 8


def method_names() -> set:
    """Names of the pose methods of this build of planarpose."""
    return {m["name"] for m in planarpose.methods()}


def spec_options(spec, seed: int) -> dict:
    """planarpose options of one call: the spec's own, plus a per-trial seed for samplers."""
    opts = spec.opts
    if spec.method == "p3p_random":
        opts["seed"] = int(seed)
    return opts


def probe(specs) -> dict:
    """label -> None if the spec runs in this build, else the reason it does not.

    A spec is tried on one noise-free, well-conditioned problem (n = 12, w = 300); a method
    missing from ``planarpose.methods()`` or an option the build rejects makes the spec
    unavailable, and the report says so.
    """
    from .simulation import camera_matrix, generate

    names = method_names()
    s = generate(
        np.random.default_rng(12345), 1, f=800.0, w=300.0, n=12, sigma_i=0.0, sigma_m=0.0, corners=False, mode=2
    )
    out = {}
    for spec in specs:
        if spec.label in out:
            continue
        if spec.method.startswith("harness:"):
            out[spec.label] = None
            continue
        if spec.method not in names:
            out[spec.label] = f"method {spec.method} not available in this build"
            continue
        try:
            estimate_candidates(spec, s.model[0], s.image[0], camera_matrix(800.0), 1)
            out[spec.label] = None
        except MethodFailed as e:
            out[spec.label] = f"{spec.method} with options {spec.opts} failed in this build: {e}"
    return out


class MethodFailed(Exception):
    pass


def estimate_candidates(spec, model, image, camera_matrix, seed):
    """Candidates of one method on one sample, best first; raises MethodFailed on library error."""
    try:
        return planarpose.estimate(spec.method, model, image, camera_matrix=camera_matrix, **spec_options(spec, seed))
    except (ValueError, RuntimeError, ArithmeticError) as e:  # PlanarPoseError is a ValueError
        raise MethodFailed(str(e)) from e


def score(candidates, r_true, t_true, mode: int):
    """(rotation error deg, translation error %) of the evaluated candidate.

    Mode 1: the first candidate (lowest reprojection error, the library's order). Mode 2: the
    returned candidate closest to the ground truth in rotation (its translation error is
    reported with it).
    """
    if not candidates:
        return math.nan, math.nan
    if mode == 1:
        c = candidates[0]
        return rotation_error_deg(c.R, r_true), translation_error_pct(c.t, t_true)
    errs = [(rotation_error_deg(c.R, r_true), translation_error_pct(c.t, t_true)) for c in candidates]
    return min(errs, key=lambda e: (e[0], e[1]))


def evaluate_samples(specs, samples, camera_matrix, mode, seeds, symmetric=False):
    """Every spec and the harness GEOMREF on every sample.

    ``samples``: ``.model`` (count, n, 2), ``.image`` (count, n, 2) pixels of the pinhole
    ``camera_matrix``, ground truth ``.r``, ``.t``. GEOMREF (refine.py) starts from the
    candidates of the paper's non-iterative methods (PNP_NONITER) among ``specs`` and minimises
    the symmetric transfer error if ``symmetric``, else the ML reprojection error.

    Returns rotation and translation error arrays (len(specs), count), NaN where a method
    failed, the number of candidates each call returned (0 on failure), and per-method failure
    messages (first few).
    """
    from .experiments import PNP_NONITER
    from .refine import geomref

    count = len(samples)
    rot = np.full((len(specs), count), np.nan)
    tra = np.full((len(specs), count), np.nan)
    nsol = np.zeros((len(specs), count), dtype=np.int64)
    msgs = [[] for _ in specs]
    pool_labels = {s.label for s in PNP_NONITER}
    for j in range(count):
        model = np.ascontiguousarray(samples.model[j])
        image = np.ascontiguousarray(samples.image[j])
        got = {}
        for i, spec in enumerate(specs):
            if spec.method.startswith("harness:"):
                continue
            try:
                cands = estimate_candidates(spec, model, image, camera_matrix, seeds[j])
            except MethodFailed as e:
                if len(msgs[i]) < 3:
                    msgs[i].append(str(e)[:200])
                continue
            got[spec.label] = cands
            nsol[i, j] = min(len(cands), MAX_COUNTED_SOLUTIONS)
            rot[i, j], tra[i, j] = score(cands, samples.r[j], samples.t[j], mode)
        for i, spec in enumerate(specs):
            if spec.method == "harness:geomref":
                pool = [c for lab, cs in got.items() if lab in pool_labels for c in cs]
                cands = geomref(pool, got.get("IPPE+HO", []), model, image, camera_matrix, symmetric, mode)
                if cands:
                    nsol[i, j] = len(cands)
                    rot[i, j], tra[i, j] = score(cands, samples.r[j], samples.t[j], mode)
                elif len(msgs[i]) < 3:
                    msgs[i].append("no compared method returned a candidate")
    return rot, tra, nsol, msgs
