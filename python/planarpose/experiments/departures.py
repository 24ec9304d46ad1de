"""Small seeded side studies that measure the effect of this reproduction's departures from the
paper where the main experiments cannot (the report's "Departures from the paper" section)."""

from __future__ import annotations

import math

import numpy as np

import planarpose

from .simulation import HEIGHT, WIDTH, camera_matrix, generate, psi_max


def psi_reading(seed: int = 0, draws: int = 200_000, kept: int = 5000) -> dict:
    """How this run reads section 4.1's psi_max (the first out-of-plane angle at which the plane's
    tilt to the viewing ray reaches 80 degrees, per sample) and what it lets through: the range
    of psi_max over draws, and the share of kept E7-like samples tilted more than 80 degrees
    from the optical axis (psi = angle of the plane normal to the optical axis)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 41]))
    f = 800.0
    pix = rng.uniform((0.0, 0.0), (WIDTH, HEIGHT), size=(draws, 2))
    ray = np.column_stack([(pix[:, 0] - WIDTH / 2) / f, (pix[:, 1] - HEIGHT / 2) / f, np.ones(draws)])
    q = rng.uniform(-1.0, 1.0, size=(draws, 2))
    axis = np.column_stack([q / np.linalg.norm(q, axis=1, keepdims=True), np.zeros(draws)])
    pm = np.degrees(psi_max(ray / np.linalg.norm(ray, axis=1, keepdims=True), axis))
    s = generate(rng, kept, f=f, w=300.0, n=20, sigma_i=3.0, sigma_m=0.0, corners=False, mode=1)
    psi = np.degrees(np.arccos(np.clip(s.r[:, 2, 2], -1.0, 1.0)))
    return {
        "psi_max_deg": [float(pm.min()), float(np.median(pm)), float(pm.max())],
        "psi_max_above_80": float(np.mean(pm > 80.0)),
        "kept_psi_above_80": float(np.mean(psi > 80.0)),
        "kept_psi_max_deg": float(psi.max()),
        "kept": len(s),
    }


def p3p_random_area_filter(seed: int = 0, trials: int = 2000) -> dict:
    """planarpose's P3P-Random redraws virtual triangles whose area is below 1 % of the model's
    bounding box. On E7-like samples (n = 20 uniform, w = 300, sigma_I = 3), the share of calls
    without a solution with that filter (planarpose's p3p_random) and without it (three uniform
    virtual points, their images predicted by the same HO homography, the raw P3P solver), and
    the share of unfiltered triangles the filter would have redrawn."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 42]))
    k = camera_matrix(800.0)
    s = generate(rng, trials, f=800.0, w=300.0, n=20, sigma_i=3.0, sigma_m=0.0, corners=False, mode=1)
    with_filter = without = small = 0
    for j in range(len(s)):
        model, image = s.model[j], s.image[j]
        try:
            planarpose.estimate("p3p_random", model, image, camera_matrix=k, homography="ho", seed=j)
        except planarpose.PlanarPoseError:
            with_filter += 1
        q = (image - k[:2, 2]) / np.diag(k)[:2]
        h = planarpose.homography(model, q, method="ho")
        lo, hi = model.min(axis=0), model.max(axis=0)
        v = rng.uniform(lo, hi, size=(3, 2))
        e1, e2 = v[1] - v[0], v[2] - v[0]
        small += abs(e1[0] * e2[1] - e1[1] * e2[0]) / 2 < 0.01 * np.prod(hi - lo)
        x = np.c_[v, np.ones(3)] @ h.T
        try:
            sols = planarpose.p3p(np.c_[v, np.zeros(3)], np.ascontiguousarray(x[:, :2] / x[:, 2:]))
        except planarpose.PlanarPoseError:
            sols = []
        without += len(sols) == 0
    n = len(s)
    return {
        "trials": n,
        "no_solution_with_filter": with_filter / n,
        "no_solution_without_filter": without / n,
        "triangles_below_1pct": small / n,
    }


def variant_effects(results: dict) -> dict:
    """Per paper baseline and experiment (E6-E29): pooled mean rotation error of the toolbox's
    version over this project's variant's; the range over experiments."""
    from .experiments import VARIANTS

    out = {}
    for paper, spec in VARIANTS.items():
        ratios = {}
        for name, res in results.items():
            if paper in res["methods"] and spec.label in res["methods"]:
                a = res["pooled"][paper]["rot"]["mean"]
                b = res["pooled"][spec.label]["rot"]["mean"]
                if a is not None and b and math.isfinite(a) and math.isfinite(b):
                    ratios[name] = a / b
        if ratios:
            out[paper] = {"variant": spec.label, "ratios": ratios}
    return out


def geomref_effect(results: dict) -> dict:
    """Pooled mean rotation error of planarpose's own geomref over the paper's GEOMREF (harness)."""
    ratios = {}
    for name, res in results.items():
        if "GEOMREF" in res["methods"] and "GEOMREF (planarpose)" in res["methods"]:
            a = res["pooled"]["GEOMREF (planarpose)"]["rot"]["mean"]
            b = res["pooled"]["GEOMREF"]["rot"]["mean"]
            if a is not None and b and math.isfinite(a) and math.isfinite(b):
                ratios[name] = a / b
    return ratios
