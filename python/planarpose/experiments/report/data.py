"""Machine-readable outputs of a reproduction run: results.csv, timing.csv, results.json."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

CSV_COLUMNS = [
    "experiment",
    "figure",
    "table",
    "mode",
    "corners",
    "sweep",
    "value",
    "f",
    "w",
    "n",
    "sigma_i",
    "sigma_m",
    "method",
    "pose_method",
    "options",
    "metric",
    "mean",
    "median",
    "std",
    "count",
    "failures",
]
TIMING_COLUMNS = ["source", "method", "n", "median_ms", "q25_ms", "q75_ms", "configs"]
METRICS = (("rot", "rotation_deg"), ("trans", "translation_pct"))


def write_csv(path, results):
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=CSV_COLUMNS)
        w.writeheader()
        for name, res in results.items():
            for pv in res["per_value"]:
                for lab in res["methods"]:
                    for key, metric in METRICS:
                        s = pv["stats"][lab][key]
                        w.writerow(
                            {
                                "experiment": name,
                                "figure": res["figure"],
                                "table": res["table"],
                                "mode": res["mode"],
                                "corners": res["corners"],
                                "sweep": res["sweep"],
                                "value": pv["value"],
                                **{k: pv["params"][k] for k in ("f", "w", "n", "sigma_i", "sigma_m")},
                                "method": lab,
                                "pose_method": res["method_names"][lab],
                                "options": json.dumps(res["method_options"][lab], sort_keys=True),
                                "metric": metric,
                                "mean": s["mean"],
                                "median": s["median"],
                                "std": s["std"],
                                "count": s["count"],
                                "failures": s["failures"],
                            }
                        )


def write_timing_csv(path, timing):
    """One row per (source, method, n): source "rust" (the Rust core) or "python" (Python calls)."""
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=TIMING_COLUMNS)
        w.writeheader()
        for source in ("rust", "python"):
            part = timing.get(source) or {}
            for lab in part.get("methods", []):
                for n in timing["grid"]:
                    n = str(n)
                    if n in part["median_ms"][lab]:
                        q = part["iqr_ms"][lab][n]
                        w.writerow(
                            {
                                "source": source,
                                "method": lab,
                                "n": n,
                                "median_ms": part["median_ms"][lab][n],
                                "q25_ms": q[0],
                                "q75_ms": q[1],
                                "configs": part["counts"][lab][n],
                            }
                        )


def write_json(path, document: dict):
    Path(path).write_text(json.dumps(clean_json(document), separators=(",", ":")))


def clean_json(o):
    """NaN/inf -> None so that the JSON is standard."""
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, dict):
        return {k: clean_json(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [clean_json(v) for v in o]
    return o
