"""Timing study of section 5.3.1 (Table 12, Figure 14): time per call against n.

Every method is timed on the same configurations, in one process, interleaved (the order of the
methods is shuffled per configuration with a seeded generator) so that drift of a shared machine
hits all methods alike. For each (method, n, configuration) the call is repeated until at least
``min_seconds`` has elapsed and the time per call is recorded; the reported figure is the median
over configurations. Times include the Python call overhead of each library's binding
(planarpose, cv2, poselib all go through one Python call per solve).
"""

from __future__ import annotations

import importlib.util
import os
import sys
import time

import numpy as np

from .experiments import EPNP, GEOMREF_LIB, HDZH_DLT, IPPE_HO, P3P_METHODS, RPNP, RPP_SP, _spec
from .simulation import camera_matrix, generate

GRID = (4, 6, 10, 60, 160, 340, 500, 700)
#: Table 12's columns, then the rest of planarpose's methods.
TABLE12 = ("IPPE+HO", "HDZh+DLT", "RPP-SP", "EPnP", "RPnP")
PLANARPOSE_SPECS = (
    (
        IPPE_HO,
        HDZH_DLT,
        RPP_SP,
        EPNP,
        RPNP,
        _spec("HDSt+DLT", "hd_sturm", homography="dlt"),
        _spec("IPPE+DLT", "ippe", homography="dlt"),
        GEOMREF_LIB,
    )
    + P3P_METHODS
    + (
        _spec("IPPE-paraperspective", "ippe_paraperspective"),
        _spec("IPPE-weak-perspective", "ippe_weak_perspective"),
        _spec("IPPE-optimal-u0", "ippe_optimal_u0"),
    )
)


def _planarpose_caller(spec, obj2, img, k, seed):
    import planarpose

    opts = spec.opts
    if spec.method == "p3p_random":
        opts["seed"] = seed
    est = planarpose.estimate

    def call():
        return est(spec.method, obj2, img, camera_matrix=k, **opts)

    return call


def _cv2_caller(flag, obj3, img, k):
    import cv2

    def call():
        return cv2.solvePnPGeneric(obj3, img, k, None, flags=flag)

    return call


def _poselib_callers(obj3, img, k):
    import poselib

    cam = {"model": "PINHOLE", "width": 640, "height": 480, "params": [k[0, 0], k[1, 1], k[0, 2], k[1, 2]]}
    ransac = {"max_reproj_error": 12.0, "max_iterations": 1000, "min_iterations": 10}

    def ransac_call():
        return poselib.estimate_absolute_pose(img, obj3, cam, ransac, {})

    return {"PoseLib (P3P-RANSAC + LO)": ransac_call}


def peers() -> dict:
    """Outside peers available here: label -> builder(obj3, img, k) -> dict label -> callable."""
    out = {}
    try:
        import cv2

        for label, flag in (
            ("OpenCV IPPE", "SOLVEPNP_IPPE"),
            ("OpenCV EPnP", "SOLVEPNP_EPNP"),
            ("OpenCV SQPnP", "SOLVEPNP_SQPNP"),
        ):
            if hasattr(cv2, flag):
                out[label] = getattr(cv2, flag)
    except ImportError:
        pass
    return out


def poselib_available() -> bool:
    return importlib.util.find_spec("poselib") is not None


def _time_call(call, min_seconds):
    call()  # warm
    reps, elapsed = 1, 0.0
    while True:
        t0 = time.perf_counter()
        for _ in range(reps):
            call()
        elapsed = time.perf_counter() - t0
        if elapsed >= min_seconds:
            return elapsed / reps
        reps = max(reps * 2, int(reps * min_seconds / max(elapsed, 1e-9)) + 1)


def run_timing(probed: dict, configs=500, grid=GRID, seed=0, min_seconds=2e-4, budget_per_cell=3.0, progress=True):
    """Median seconds per call, per method label and n. Returns a JSON-ready dict."""
    from .runner import code_version

    specs = [s for s in PLANARPOSE_SPECS if probed.get(s.label, "not probed") is None]
    missing = [s.label for s in PLANARPOSE_SPECS if probed.get(s.label, "not probed") is not None]
    cvpeers = peers()
    use_poselib = poselib_available()
    k = camera_matrix(800.0)
    rng = np.random.default_rng(np.random.SeedSequence([seed, 12, 0]))
    times = {}  # label -> n -> list of per-call seconds
    failures = {}
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(grid) * configs, desc="timing", unit="config", file=sys.stderr, dynamic_ncols=True)
    t_start = time.perf_counter()
    load0 = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    for n in grid:
        samples = generate(rng, configs, f=800.0, w=300.0, n=n, sigma_i=1.0, sigma_m=0.0, corners=False, mode=2)
        spent = {}
        for j in range(configs):
            obj2 = np.ascontiguousarray(samples.model[j])
            obj3 = np.ascontiguousarray(np.column_stack([obj2, np.zeros(n)]))
            img = np.ascontiguousarray(samples.image[j])
            calls = {s.label: _planarpose_caller(s, obj2, img, k, int(rng.integers(1 << 62))) for s in specs}
            for label, flag in cvpeers.items():
                calls[label] = _cv2_caller(flag, obj3, img, k)
            if use_poselib:
                calls.update(_poselib_callers(obj3, img, k))
            order = list(calls)
            rng.shuffle(order)
            for label in order:
                if spent.get(label, 0.0) > budget_per_cell:
                    continue
                t0 = time.perf_counter()
                try:
                    per = _time_call(calls[label], min_seconds)
                except Exception as e:
                    failures.setdefault(label, {}).setdefault(str(n), str(e)[:120])
                    spent[label] = spent.get(label, 0.0) + time.perf_counter() - t0
                    continue
                spent[label] = spent.get(label, 0.0) + time.perf_counter() - t0
                times.setdefault(label, {}).setdefault(str(n), []).append(per)
            if bar is not None:
                bar.update(1)
    if bar is not None:
        bar.close()
    med = {lab: {n: float(np.median(v)) * 1e3 for n, v in d.items()} for lab, d in times.items()}
    q = {
        lab: {n: [float(np.percentile(v, 25)) * 1e3, float(np.percentile(v, 75)) * 1e3] for n, v in d.items()}
        for lab, d in times.items()
    }
    counts = {lab: {n: len(v) for n, v in d.items()} for lab, d in times.items()}
    order = [s.label for s in specs] + list(cvpeers) + (["PoseLib (P3P-RANSAC + LO)"] if use_poselib else [])
    return {
        "grid": list(grid),
        "configs": configs,
        "seed": seed,
        "median_ms": med,
        "iqr_ms": q,
        "counts": counts,
        "methods": [m for m in order if m in med],
        "unavailable": missing,
        "failures": failures,
        "outside_peers": list(cvpeers) + (["PoseLib (P3P-RANSAC + LO)"] if use_poselib else []),
        "seconds": time.perf_counter() - t_start,
        "loadavg_start": load0,
        "loadavg_end": os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan"),
        "cpu_count": os.cpu_count(),
        "code_version": code_version(),
        "setup": "w = 300, sigma_I = 1, sigma_M = 0, points uniform, valid poses of section 4.1 (no ambiguity test); "
        f"{configs} configurations per n; each call repeated for >= {min_seconds * 1e3:.1f} ms; "
        "median over configurations",
    }
