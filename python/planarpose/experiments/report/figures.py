"""Figures of a reproduction run (PNG): rows of four panels laid out like the paper's Figures
1-6 and 8/10/11, and Figure 14 (time against n). A figure is redrawn only when the data drawn
(or this module) changed: a hash sidecar in OUT/cache/figures."""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

from ..experiments import P3P_EXPERIMENTS, SWEEP_LABEL, VARIANTS
from .data import clean_json

P3P_LABELS = ("P3P-Random", "P3P-Regular", "RPnP-Virtual")

COLORS = {
    "IPPE+HO": "#d62728",
    "IPPE+DLT": "#ff7f0e",
    "IPPE+TAUB": "#bcbd22",
    "IPPE+MLGN": "#e377c2",
    "IPPE+STGN": "#8c564b",
    "HDZh+DLT": "#1f77b4",
    "HDSt+DLT": "#17becf",
    "RPP-SP": "#2ca02c",
    "EPnP": "#9467bd",
    "RPnP": "#7f7f7f",
    "GEOMREF": "#000000",
    "GEOMREF (planarpose)": "#8c564b",
    "P3P-Random": "#1f77b4",
    "P3P-Regular": "#2ca02c",
    "RPnP-Virtual": "#9467bd",
}
# This project's variant of a paper baseline: the baseline's colour, dotted.
VARIANT_OF = {spec.label: paper for paper, spec in VARIANTS.items()}
for _variant, _paper in VARIANT_OF.items():
    COLORS[_variant] = COLORS[_paper]

#: What the legend notes about the two kinds of RPP-SP / EPnP line.
VARIANT_NOTE = (
    "RPP-SP and EPnP (solid) are the RPnP toolbox's code as the paper ran it; RPP-SP converged and "
    "EPnP+GN (dotted, same colour) are this project's stronger versions"
)


def line_style(label):
    if label.startswith("GEOMREF"):
        return "--"
    return ":" if label in VARIANT_OF else "-"


def plot_labels(res, p3p=False):
    """The methods drawn for one experiment."""
    ms = res["methods"]
    if p3p:
        return [m for m in ("IPPE+HO", *P3P_LABELS) if m in ms]
    if res["name"] in ("E1", "E2", "E3", "E4", "E5"):
        return [m for m in ms if m.startswith("IPPE+")] + [m for m in ("HDZh+DLT", "HDSt+DLT") if m in ms]
    return [m for m in ms if m not in P3P_LABELS]


def _sidecar(path):
    path = Path(path)
    return path.parent / "cache" / "figures" / (path.name + ".sha")


def _digest(payload):
    """Hash of the data drawn and of this module's source (the drawing code)."""
    h = hashlib.sha256(Path(__file__).read_bytes())
    h.update(json.dumps(clean_json(payload), sort_keys=True, default=str).encode())
    return h.hexdigest()


def _unchanged(path, payload) -> bool:
    """True if `path` exists and was drawn from the same data (sidecar hash in OUT/cache/figures)."""
    side = _sidecar(path)
    return Path(path).exists() and side.exists() and side.read_text() == _digest(payload)


def _save(fig, path, payload):
    fig.savefig(path, dpi=80)
    side = _sidecar(path)
    side.parent.mkdir(parents=True, exist_ok=True)
    side.write_text(_digest(payload))


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_rows(rows, path, title, note=None):
    """rows: [(result, labels, row title)]; 4 panels per row like the paper's Figures 1-6
    (mean and median rotation and translation error against the swept variable). ``result``
    needs "values", "sweep" and "per_value" [{"stats": {label: {"rot"/"trans": {...}}}}].
    Skipped when the PNG already shows the same data."""
    payload = [title, note] + [
        [r["values"], labels, rt, [{m: pv["stats"][m] for m in labels} for pv in r["per_value"]]]
        for r, labels, rt in rows
    ]
    if _unchanged(path, payload):
        return
    plt = _pyplot()
    panels = (
        ("rot", "mean", "mean rotation error (deg)"),
        ("rot", "median", "median rotation error (deg)"),
        ("trans", "mean", "mean translation error (%)"),
        ("trans", "median", "median translation error (%)"),
    )
    fig, axes = plt.subplots(len(rows), 4, figsize=(17, 3.3 * len(rows) + 0.8 + (0.3 if note else 0)), squeeze=False)
    for r, (res, labels, rtitle) in enumerate(rows):
        xs = res["values"]
        ref = "IPPE+HO" if "IPPE+HO" in labels else (labels[0] if labels else None)
        for c, (metric, stat, ylab) in enumerate(panels):
            ax = axes[r][c]
            top = 0.0
            refmax = 0.0
            for lab in labels:
                ys = [pv["stats"][lab][metric][stat] for pv in res["per_value"]]
                ys = [y if y is not None and math.isfinite(y) else float("nan") for y in ys]
                ax.plot(
                    xs,
                    ys,
                    marker="o",
                    ms=3.5,
                    lw=2.2 if lab == ref else 1.3,
                    label=lab,
                    color=COLORS.get(lab),
                    ls=line_style(lab),
                )
                finite = [y for y in ys if math.isfinite(y)]
                if finite:
                    top = max(top, max(finite))
                    if lab in (ref, "GEOMREF"):
                        refmax = max(refmax, max(finite))
            if refmax > 0 and top > 4 * refmax:
                ax.set_ylim(0, 4 * refmax)
                ax.text(
                    0.99,
                    0.98,
                    "some curves clipped",
                    transform=ax.transAxes,
                    ha="right",
                    va="top",
                    fontsize=7,
                    color="gray",
                )
            else:
                ax.set_ylim(0, top * 1.05 if top > 0 else 1)
            ax.set_xlabel(SWEEP_LABEL.get(res["sweep"], res["sweep"]))
            ax.set_ylabel(ylab, fontsize=9)
            ax.grid(alpha=0.3)
            if c == 0:
                ax.set_title(rtitle, loc="left", fontsize=10)
        axes[r][3].legend(fontsize=7, loc="center left", bbox_to_anchor=(1.02, 0.5))
    fig.suptitle(title, fontsize=12)
    if note:
        fig.text(0.5, 0.003, note, ha="center", va="bottom", fontsize=8, color="#444")
    fig.tight_layout(rect=(0, 0.02 if note else 0, 1, 1))
    _save(fig, path, payload)
    plt.close(fig)


def row_title(res):
    p = res["params"]
    fixed = [f"{k}={p[k]}" for k in ("w", "n", "sigma_i", "sigma_m") if k != res["sweep"]]
    return f"{res['name']} (Mode {res['mode']}{', corners' if res['corners'] else ''}): " + ", ".join(fixed)


def make_figures(out, results, timing):
    """Per-experiment PNGs, the paper-figure composites, Figure 6 and Figure 14. Returns names."""
    out = Path(out)
    made = {}
    for name, res in results.items():
        labels = plot_labels(res)
        note = VARIANT_NOTE if any(m in VARIANT_OF for m in labels) else None
        plot_rows([(res, labels, row_title(res))], out / f"{name}.png", f"{name} (paper Figure {res['figure']})", note)
        made[name] = f"{name}.png"
        if name in P3P_EXPERIMENTS and any(m in res["methods"] for m in P3P_LABELS):
            plot_rows(
                [(res, plot_labels(res, p3p=True), row_title(res))],
                out / f"{name}_p3p.png",
                f"{name}: IPPE+HO against P3P on virtual correspondences (paper Figure 6)",
            )
            made[f"{name}_p3p"] = f"{name}_p3p.png"
    for fig in (1, 2, 3, 4, 5):
        rows = [(r, plot_labels(r), row_title(r)) for r in results.values() if r["figure"] == fig]
        if rows:
            note = VARIANT_NOTE if fig > 1 else None
            plot_rows(rows, out / f"figure{fig}.png", f"Paper Figure {fig}: this run", note)
            made[f"figure{fig}"] = f"figure{fig}.png"
    rows = [
        (results[e], plot_labels(results[e], p3p=True), row_title(results[e]))
        for e in P3P_EXPERIMENTS
        if e in results and any(m in results[e]["methods"] for m in P3P_LABELS)
    ]
    if rows:
        plot_rows(rows, out / "figure6.png", "Paper Figure 6: this run")
        made["figure6"] = "figure6.png"
    if timing and (timing.get("rust", {}).get("median_ms") or timing.get("python", {}).get("median_ms")):
        plot_timing(timing, out / "figure14.png")
        made["figure14"] = "figure14.png"
    return made


def plot_timing(timing, path):
    """Figure 14, twice: the Rust core (this project's implementation of every method) and the
    Python calls beside the outside peers (each library's own implementation)."""
    rust = timing.get("rust", {}).get("median_ms") or {}
    py = timing.get("python", {}).get("median_ms") or {}
    payload = [rust, py]
    if _unchanged(path, payload):
        return
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(16, 6))
    palette = plt.get_cmap("tab20")
    markers = "osd^v<>pPhX*"
    panels = (
        (axes[0], rust, timing.get("rust", {}).get("methods", list(rust)), "Rust core: this project's implementation"),
        (axes[1], py, timing.get("python", {}).get("methods", list(py)), "Python calls: planarpose and outside peers"),
    )
    peers = set(timing.get("python", {}).get("outside_peers", []))
    for ax, med, labels, title in panels:
        for i, lab in enumerate(labels):
            d = med.get(lab, {})
            ns = [n for n in timing["grid"] if str(n) in d]
            if not ns:
                continue
            color = COLORS.get(lab) or palette((2 * i + (i // 10)) % 20)
            if lab == "IPPE+HO":
                color = "#d62728"
            ax.plot(
                ns,
                [d[str(n)] for n in ns],
                marker=markers[i % len(markers)],
                ms=4,
                label=lab,
                color=color,
                ls="--" if lab in peers else line_style(lab),
                lw=2.4 if lab == "IPPE+HO" else 1.2,
            )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(title + " (median time per call)", fontsize=10)
        ax.set_xlabel("n")
        ax.set_ylabel("ms")
        ax.grid(alpha=0.3, which="both")
        if med:
            ax.legend(fontsize=7, loc="upper left", ncol=2)
        else:
            ax.text(0.5, 0.5, "not measured", transform=ax.transAxes, ha="center")
    fig.suptitle("Paper Figure 14 / Table 12: this run (dashed: outside peers; dotted: this project's variants)")
    fig.tight_layout()
    _save(fig, path, payload)
    plt.close(fig)
