"""Shared machinery of the paper's real-data protocols (§5.1 windows, §5.2 sub-patterns):
running the compared methods on a subset of correspondences, scoring them against a gold
standard, and the cumulative error plots."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

import planarpose

from .geometry import CandidateRecord, pose_error
from .outputs import write_bytes_atomic

#: The paper's compared methods, in planarpose's names (IPPE is IPPE+HO).
PAPER_METHODS = ("ippe", "hd_zhang", "epnp", "rpnp", "rpp_sp", "geomref")
METHOD_LABELS = {
    "ippe": "IPPE+HO",
    "hd_zhang": "HDZh",
    "epnp": "EPnP",
    "rpnp": "RPnP",
    "rpp_sp": "RPP-SP",
    "geomref": "GEOMREF",
}


def check_methods(methods: Iterable[str]) -> list[str]:
    """The method names, each checked against :func:`planarpose.methods` (PlanarPoseError
    naming an unknown one and listing the valid names)."""
    known = [m["name"] for m in planarpose.methods()]
    names = [str(m).strip() for m in methods if str(m).strip()]
    if not names:
        raise planarpose.PlanarPoseError(f"no method given; choose among {', '.join(known)}")
    unknown = [m for m in names if m not in known]
    if unknown:
        raise planarpose.PlanarPoseError(f"unknown method {unknown[0]!r}; choose among {', '.join(known)}")
    return list(dict.fromkeys(names))


def best_pose(method: str, obj: np.ndarray, img: np.ndarray, camera: planarpose.Camera) -> CandidateRecord | None:
    """The best candidate of ``method`` on these correspondences (None when it fails)."""
    try:
        cands = planarpose.estimate(method, obj, img, camera)
    except (planarpose.PlanarPoseError, ValueError, RuntimeError):
        return None
    if not cands:
        return None
    return CandidateRecord.from_candidate(cands[0])


def score_methods(methods: Sequence[str], obj, img, camera: planarpose.Camera, gold: CandidateRecord) -> dict:
    """Rotation (deg) and translation (%) errors of each method against the gold standard."""
    out: dict[str, dict[str, float] | None] = {}
    for m in methods:
        c = best_pose(m, obj, img, camera)
        if c is None:
            out[m] = None
        else:
            e = pose_error(c.R, c.t, gold.R, gold.t)
            out[m] = {"rotation_deg": e["rotation_deg"], "translation_pct": e["translation_pct"]}
    return out


def cumulative_plots(
    rows: Sequence[dict],
    group_key: str,
    path: str | Path,
    *,
    group_label: str,
    title: str,
    max_rot: float = 10.0,
    max_trans: float = 10.0,
) -> Path | None:
    """Cumulative error distributions per method: one column per group (sub-pattern size m or
    window radius r), rotation (deg) on the top row, translation (%) on the bottom row.

    ``rows``: dicts with ``group_key``, ``method``, ``rotation_deg``, ``translation_pct``.
    Returns the written path (PNG), or None when there is nothing to plot.
    """
    rows = [r for r in rows if r.get("rotation_deg") is not None]
    if not rows:
        return None
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    groups = sorted({r[group_key] for r in rows})
    methods = [m for m in PAPER_METHODS if any(r["method"] == m for r in rows)]
    methods += sorted({r["method"] for r in rows} - set(methods))
    fig, axs = plt.subplots(2, len(groups), figsize=(3.2 * len(groups), 6), squeeze=False)
    for j, g in enumerate(groups):
        sel = [r for r in rows if r[group_key] == g]
        n_bar = np.mean([r.get("n", np.nan) for r in sel]) if sel and "n" in sel[0] else np.nan
        for i, (key, lim, unit) in enumerate((("rotation_deg", max_rot, "deg"), ("translation_pct", max_trans, "%"))):
            ax = axs[i, j]
            for m in methods:
                v = np.sort([r[key] for r in sel if r["method"] == m])
                if len(v) == 0:
                    continue
                ax.plot(
                    np.r_[0.0, v], np.r_[0.0, np.arange(1, len(v) + 1) / len(v)], label=METHOD_LABELS.get(m, m), lw=1.3
                )
            ax.set_xlim(0, lim)
            ax.set_ylim(0, 1.01)
            ax.grid(alpha=0.3)
            ax.set_xlabel(f"{'rotation' if i == 0 else 'translation'} error ({unit})")
            if j == 0:
                ax.set_ylabel("fraction of samples")
            if i == 0:
                sub = f"{group_label} = {g:g}" if isinstance(g, float) else f"{group_label} = {g}"
                if np.isfinite(n_bar):
                    sub += f"  (n̄ = {n_bar:.1f})"
                ax.set_title(sub, fontsize=9)
    axs[0, 0].legend(fontsize=7, loc="lower right")
    fig.suptitle(title)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    plt.close(fig)
    path = Path(path)
    write_bytes_atomic(path, buffer.getvalue())
    return path


def summarise(rows: Sequence[dict], group_key: str) -> list[dict]:
    """Mean and median errors per (group, method)."""
    out = []
    keys = sorted(
        {(r[group_key], r["method"]) for r in rows if r.get("rotation_deg") is not None},
        key=lambda k: (k[0], PAPER_METHODS.index(k[1]) if k[1] in PAPER_METHODS else 99),
    )
    for g, m in keys:
        sel = [r for r in rows if r[group_key] == g and r["method"] == m and r.get("rotation_deg") is not None]
        rot = np.array([r["rotation_deg"] for r in sel])
        tr = np.array([r["translation_pct"] for r in sel])
        out.append(
            {
                group_key: g,
                "method": m,
                "samples": len(sel),
                "rotation_mean_deg": float(rot.mean()),
                "rotation_median_deg": float(np.median(rot)),
                "translation_mean_pct": float(tr.mean()),
                "translation_median_pct": float(np.median(tr)),
            }
        )
    return out
