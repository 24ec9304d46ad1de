"""Timing study of section 5.3.1 (Table 12, Figure 14): time per call against n, two ways.

- **Rust core** (the table the claims are judged on): every planarpose method called directly in
  Rust (``crates/planarpose/examples/time_methods.rs``, built and run here with cargo), single
  thread, on normalised image points: the algorithms as this project implements them, without
  any binding overhead. Needs the source tree and a Rust toolchain; otherwise it is reported as
  not measured.
- **Python calls**: ``planarpose.estimate`` from Python, beside OpenCV's and PoseLib's Python
  calls — what a Python user pays, including each binding's per-call cost.

Both time the same configurations (section 4.1 scenes, seeded). Methods are interleaved in a
seeded shuffled order per configuration so that drift of a shared machine hits all alike; each
(method, n, configuration) call is repeated until ``min_seconds`` has elapsed, and the reported
figure is the median over configurations.
"""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from .experiments import (
    EPNP,
    EPNP_GN,
    GEOMREF_LIB,
    HDZH_DLT,
    IPPE_HO,
    P3P_METHODS,
    RPNP,
    RPP_SP,
    RPP_SP_CONVERGED,
    _spec,
)
from .simulation import camera_matrix, generate

GRID = (4, 6, 10, 60, 160, 340, 500, 700)
#: Table 12's columns (RPP-SP and EPnP as the paper ran them), this project's variants of them,
#: then the rest of planarpose's methods.
PLANARPOSE_SPECS = (
    (
        IPPE_HO,
        HDZH_DLT,
        RPP_SP,
        EPNP,
        RPNP,
        RPP_SP_CONVERGED,
        EPNP_GN,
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


#: Homography estimators timed alone in Rust (the claim that HO is 5-6x faster than the DLT).
HOMOGRAPHY_SPECS = (("HO (homography)", "ho"), ("DLT (homography)", "dlt"))
_ROOT = Path(__file__).resolve().parents[3]


def timing_configurations(configs, grid=GRID, seed=0):
    """n -> the seeded section 4.1 samples (w = 300, sigma_I = 1, no ambiguity test) timed at n."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 12, 0]))
    return {
        n: generate(rng, configs, f=800.0, w=300.0, n=n, sigma_i=1.0, sigma_m=0.0, corners=False, mode=2) for n in grid
    }


def _quantile_table(times):
    """label -> n -> list of seconds  =>  (median ms, [q25, q75] ms, counts)."""
    med = {lab: {n: float(np.median(v)) * 1e3 for n, v in d.items()} for lab, d in times.items()}
    q = {
        lab: {n: [float(np.percentile(v, 25)) * 1e3, float(np.percentile(v, 75)) * 1e3] for n, v in d.items()}
        for lab, d in times.items()
    }
    counts = {lab: {n: len(v) for n, v in d.items()} for lab, d in times.items()}
    return med, q, counts


def run_python_timing(specs, configs_by_n, seed=0, min_seconds=2e-4, budget_per_cell=3.0, progress=True):
    """planarpose.estimate from Python and the outside peers' Python calls, per label and n."""
    cvpeers = peers()
    use_poselib = poselib_available()
    k = camera_matrix(800.0)
    rng = np.random.default_rng(np.random.SeedSequence([seed, 12, 1]))
    times, failures = {}, {}
    bar = None
    if progress:
        from tqdm import tqdm

        total = sum(len(s) for s in configs_by_n.values())
        bar = tqdm(total=total, desc="timing (Python)", unit="config", file=sys.stderr, dynamic_ncols=True)
    load0 = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    t_start = time.perf_counter()
    for n, samples in configs_by_n.items():
        spent = {}
        for j in range(len(samples)):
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
    med, q, counts = _quantile_table(times)
    outside = list(cvpeers) + (["PoseLib (P3P-RANSAC + LO)"] if use_poselib else [])
    order = [s.label for s in specs] + outside
    return {
        "grid": list(configs_by_n),
        "median_ms": med,
        "iqr_ms": q,
        "counts": counts,
        "methods": [m for m in order if m in med],
        "failures": failures,
        "outside_peers": outside,
        "seconds": time.perf_counter() - t_start,
        "loadavg_start": load0,
        "loadavg_end": os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan"),
        "setup": f"planarpose.estimate (pixels through K) and the peers' Python calls; each call repeated for "
        f">= {min_seconds * 1e3:.1f} ms, at most {budget_per_cell:.0f} s per method and n",
    }


def _write_scenes(path, configs_by_n, k):
    """The configurations in time_methods' --scenes format: per configuration, little-endian
    f64 n, the n model points, the n normalised image points."""
    with open(path, "wb") as fh:
        for n, samples in configs_by_n.items():
            for j in range(len(samples)):
                norm = (samples.image[j] - k[:2, 2]) / np.diag(k)[:2]
                fh.write(np.concatenate([[n], samples.model[j].ravel(), norm.ravel()]).astype("<f8").tobytes())


def rust_timing_unavailable() -> str | None:
    """Why the Rust timing cannot run here (no source tree, no cargo), or None."""
    if not (_ROOT / "crates" / "planarpose" / "examples" / "time_methods.rs").exists():
        return "the planarpose source tree is not next to this installation"
    if shutil.which("cargo") is None:
        return "cargo (the Rust toolchain) is not on PATH"
    return None


def run_rust_timing(specs, configs_by_n, seed=0, min_seconds=2e-4, progress=True):
    """Every spec (and the homography estimators alone) timed by time_methods in Rust."""
    why = rust_timing_unavailable()
    if why:
        return {"unavailable_reason": why}
    k = camera_matrix(800.0)
    args = []
    for s in specs:
        args += ["--spec", f"{s.label}|{s.method}|{s.opts.get('homography', '')}"]
    for label, h in HOMOGRAPHY_SPECS:
        args += ["--spec", f"{label}|homography|{h}"]
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        scenes = Path(tmp) / "scenes.f64"
        _write_scenes(scenes, configs_by_n, k)
        cmd = ["cargo", "run", "--quiet", "--release", "-p", "planarpose", "--example", "time_methods", "--"]
        cmd += ["--scenes", str(scenes), "--min-seconds", repr(min_seconds), "--seed", str(seed), *args]
        if progress:
            print("timing (Rust): building and running time_methods ...", file=sys.stderr)
        try:
            run = subprocess.run(cmd, cwd=_ROOT, capture_output=True, text=True, check=False)
        except OSError as e:
            return {"unavailable_reason": f"cannot run cargo: {e}"}
    if run.returncode != 0:
        return {"unavailable_reason": f"time_methods failed: {run.stderr.strip()[-300:]}"}
    times_ms, q, counts, failures = {}, {}, {}, {}
    for line in run.stdout.splitlines():
        row = json.loads(line)
        lab, n = row["label"], str(row["n"])
        if row["median_s"] is not None:
            times_ms.setdefault(lab, {})[n] = row["median_s"] * 1e3
            q.setdefault(lab, {})[n] = [row["q25_s"] * 1e3, row["q75_s"] * 1e3]
            counts.setdefault(lab, {})[n] = row["configs"]
        if row["failures"]:
            failures.setdefault(lab, {})[n] = row["failures"]
    order = [s.label for s in specs] + [lab for lab, _ in HOMOGRAPHY_SPECS]
    return {
        "grid": list(configs_by_n),
        "median_ms": times_ms,
        "iqr_ms": q,
        "counts": counts,
        "methods": [m for m in order if m in times_ms],
        "failures": failures,
        "seconds": time.perf_counter() - t0,
        "setup": "methods::estimate in Rust (crates/planarpose/examples/time_methods.rs, release build, single "
        f"thread) on normalised image points; each call repeated for >= {min_seconds * 1e3:.1f} ms",
    }


def run_timing(probed: dict, configs=500, grid=GRID, seed=0, min_seconds=2e-4, budget_per_cell=3.0, progress=True):
    """The timing study: Rust core and Python calls on the same configurations. JSON-ready."""
    from .runner import code_version

    specs = [s for s in PLANARPOSE_SPECS if probed.get(s.label, "not probed") is None]
    missing = [s.label for s in PLANARPOSE_SPECS if probed.get(s.label, "not probed") is not None]
    configs_by_n = timing_configurations(configs, grid, seed)
    t0 = time.perf_counter()
    rust = run_rust_timing(specs, configs_by_n, seed, min_seconds, progress)
    python = run_python_timing(specs, configs_by_n, seed, min_seconds, budget_per_cell, progress)
    return {
        "grid": list(grid),
        "configs": configs,
        "seed": seed,
        "rust": rust,
        "python": python,
        "unavailable": missing,
        "seconds": time.perf_counter() - t0,
        "cpu_count": os.cpu_count(),
        "code_version": code_version(),
        "setup": "w = 300, sigma_I = 1, sigma_M = 0, points uniform, valid poses of section 4.1 (no ambiguity test); "
        f"{configs} configurations per n; median over configurations",
    }
