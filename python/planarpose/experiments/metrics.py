"""Error metrics of section 4.3 and their summary statistics."""

from __future__ import annotations

import math

import numpy as np

import planarpose


def rotation_error_deg(r_est: np.ndarray, r_true: np.ndarray) -> float:
    """Angle (degrees) of R_est^T R_true, by the core's ``planarpose.rotation_angle`` (accurate
    near 0 and near 180 degrees)."""
    return math.degrees(float(planarpose.rotation_angle(r_est, r_true)))


def translation_error_pct(t_est: np.ndarray, t_true: np.ndarray) -> float:
    """100 ||t_est - t_true|| / ||t_true||."""
    t_true = np.asarray(t_true, dtype=float)
    return 100.0 * float(np.linalg.norm(np.asarray(t_est, dtype=float) - t_true) / np.linalg.norm(t_true))


def summarize(values: np.ndarray) -> dict:
    """mean, median, std (ddof = 1) over the finite values; count of finite and of failed (NaN)."""
    v = np.asarray(values, dtype=float)
    ok = np.isfinite(v)
    f = v[ok]
    out = {"count": int(f.size), "failures": int(v.size - f.size)}
    if f.size:
        out.update(
            mean=float(np.mean(f)), median=float(np.median(f)), std=float(np.std(f, ddof=1)) if f.size > 1 else 0.0
        )
    else:
        out.update(mean=float("nan"), median=float("nan"), std=float("nan"))
    return out
