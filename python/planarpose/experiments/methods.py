"""Calling the compared methods through ``planarpose.estimate`` and scoring them (Mode 1 / 2)."""

from __future__ import annotations

import math

import numpy as np

from .metrics import rotation_error_deg, translation_error_pct


def _planarpose():
    import planarpose

    return planarpose


def available_methods() -> dict:
    """name -> info dict of the methods this build of planarpose provides ({} if none)."""
    try:
        pp = _planarpose()
        listing = pp.methods()
    except Exception:
        return {}
    out = {}
    for m in listing:
        if isinstance(m, dict):
            out[m["name"]] = dict(m)
        else:
            out[m.name] = {
                k: getattr(m, k) for k in ("name", "min_points", "max_solutions", "exact", "citation") if hasattr(m, k)
            }
    return out


def spec_options(spec, seed: int) -> dict:
    """planarpose options of one call: the spec's own, plus a per-trial seed for samplers."""
    opts = spec.opts
    if spec.method == "p3p_random":
        opts["seed"] = int(seed)
    return opts


def probe(specs) -> dict:
    """label -> None if the spec runs in this build, else the reason it does not.

    A spec is tried on one noise-free, well-conditioned problem (n = 12, w = 300); a method
    missing from ``planarpose.methods()`` or an option the build rejects (e.g. a homography
    estimator not yet implemented) makes the spec unavailable, and the report says so.
    """
    from .simulation import camera_matrix, generate

    avail = available_methods()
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
        if spec.method not in avail:
            out[spec.label] = f"method {spec.method} not available in this build"
            continue
        try:
            run_one(spec, s.model[0], s.image[0], camera_matrix(800.0), 1)
            out[spec.label] = None
        except MethodFailed as e:
            out[spec.label] = f"{spec.method} with options {spec.opts} failed in this build: {e}"
    return out


class MethodFailed(Exception):
    pass


def run_one(spec, model, image, camera_matrix, seed):
    """Candidates of one method on one sample, best first; raises MethodFailed on library error."""
    pp = _planarpose()
    try:
        return pp.estimate(spec.method, model, image, camera_matrix=camera_matrix, **spec_options(spec, seed))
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


def evaluate_samples(specs, samples, f, mode, seeds, sigma_m=0.0):
    """Error arrays (len(specs), count) of rotation and translation, NaN where a method failed,
    and per-method failure messages (first few). The harness GEOMREF (refine.py) starts from the
    candidates of the planarpose methods among PNP_NONITER in `specs`."""
    from .experiments import PNP_NONITER
    from .refine import geomref
    from .simulation import camera_matrix

    k = camera_matrix(f)
    count = len(samples)
    rot = np.full((len(specs), count), np.nan)
    tra = np.full((len(specs), count), np.nan)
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
                cands = run_one(spec, model, image, k, seeds[j])
            except MethodFailed as e:
                if len(msgs[i]) < 3:
                    msgs[i].append(str(e)[:200])
                continue
            got[spec.label] = cands
            rot[i, j], tra[i, j] = score(cands, samples.r[j], samples.t[j], mode)
        for i, spec in enumerate(specs):
            if spec.method == "harness:geomref":
                pool = [c for lab, cs in got.items() if lab in pool_labels for c in cs]
                cands = geomref(pool, got.get("IPPE+HO", []), model, image, k, sigma_m, mode)
                if cands:
                    rot[i, j], tra[i, j] = score(cands, samples.r[j], samples.t[j], mode)
                elif len(msgs[i]) < 3:
                    msgs[i].append("no compared method returned a candidate")
    return rot, tra, msgs
