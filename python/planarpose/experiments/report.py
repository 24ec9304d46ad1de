"""Outputs of a reproduction run: CSV, JSON, figures (PNG), Markdown and HTML reports."""

from __future__ import annotations

import csv
import hashlib
import html
import json
import math
import re
from pathlib import Path

from .claims import PAPER_TABLE12, timing_ratios
from .experiments import HE_LABEL, HE_METHODS, P3P_EXPERIMENTS, SWEEP_LABEL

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
TIMING_COLUMNS = ["method", "n", "median_ms", "q25_ms", "q75_ms", "configs"]
METRICS = (("rot", "rotation_deg"), ("trans", "translation_pct"))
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


def _f(x, digits=3):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    if x == 0:
        return "0"
    if abs(x) >= 1000:
        return f"{x:.0f}"
    if abs(x) < 10**-digits:
        return f"{x:.2e}"
    return f"{x:.{digits}f}"


# --- CSV / JSON ------------------------------------------------------------------------------------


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
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=TIMING_COLUMNS)
        w.writeheader()
        for lab in timing["methods"]:
            for n in timing["grid"]:
                n = str(n)
                if n in timing["median_ms"][lab]:
                    q = timing["iqr_ms"][lab][n]
                    w.writerow(
                        {
                            "method": lab,
                            "n": n,
                            "median_ms": timing["median_ms"][lab][n],
                            "q25_ms": q[0],
                            "q75_ms": q[1],
                            "configs": timing["counts"][lab][n],
                        }
                    )


def write_json(path, run_info, results, timing, claims):
    doc = {
        "run": run_info,
        "experiments": results,
        "timing": timing,
        "timing_ratios": timing_ratios(timing) if timing else None,
        "claims": claims,
    }
    Path(path).write_text(json.dumps(_clean(doc), separators=(",", ":")))


def _clean(o):
    """NaN/inf -> None so that the JSON is standard."""
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, dict):
        return {k: _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    return o


# --- Figures ---------------------------------------------------------------------------------------


def _plot_labels(res, p3p=False):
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
    h.update(json.dumps(_clean(payload), sort_keys=True, default=str).encode())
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


def plot_rows(rows, path, title):
    """rows: [(result, labels, row title)]; 4 panels per row like the paper's Figures 1-6.
    Skipped when the PNG already shows the same data."""
    payload = [title] + [
        [r["values"], labels, rt, [{m: pv["stats"][m] for m in labels} for pv in r["per_value"]]]
        for r, labels, rt in rows
    ]
    if _unchanged(path, payload):
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = (
        ("rot", "mean", "mean rotation error (deg)"),
        ("rot", "median", "median rotation error (deg)"),
        ("trans", "mean", "mean translation error (%)"),
        ("trans", "median", "median translation error (%)"),
    )
    fig, axes = plt.subplots(len(rows), 4, figsize=(17, 3.3 * len(rows) + 0.8), squeeze=False)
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
                    ls="--" if lab.startswith("GEOMREF") else "-",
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
    fig.tight_layout()
    _save(fig, path, payload)
    plt.close(fig)


def _row_title(res):
    p = res["params"]
    fixed = [f"{k}={p[k]}" for k in ("w", "n", "sigma_i", "sigma_m") if k != res["sweep"]]
    return f"{res['name']} (Mode {res['mode']}{', corners' if res['corners'] else ''}): " + ", ".join(fixed)


def make_figures(out, results, timing):
    """Per-experiment PNGs, the paper-figure composites, Figure 6 and Figure 14. Returns names."""
    out = Path(out)
    made = {}
    for name, res in results.items():
        plot_rows(
            [(res, _plot_labels(res), _row_title(res))], out / f"{name}.png", f"{name} (paper Figure {res['figure']})"
        )
        made[name] = f"{name}.png"
        if name in P3P_EXPERIMENTS and any(m in res["methods"] for m in P3P_LABELS):
            plot_rows(
                [(res, _plot_labels(res, p3p=True), _row_title(res))],
                out / f"{name}_p3p.png",
                f"{name}: IPPE+HO against P3P on virtual correspondences (paper Figure 6)",
            )
            made[f"{name}_p3p"] = f"{name}_p3p.png"
    for fig in (1, 2, 3, 4, 5):
        rows = [(r, _plot_labels(r), _row_title(r)) for r in results.values() if r["figure"] == fig]
        if rows:
            plot_rows(rows, out / f"figure{fig}.png", f"Paper Figure {fig}: this run")
            made[f"figure{fig}"] = f"figure{fig}.png"
    rows = [
        (results[e], _plot_labels(results[e], p3p=True), _row_title(results[e]))
        for e in P3P_EXPERIMENTS
        if e in results and any(m in results[e]["methods"] for m in P3P_LABELS)
    ]
    if rows:
        plot_rows(rows, out / "figure6.png", "Paper Figure 6: this run")
        made["figure6"] = "figure6.png"
    if timing and timing["methods"]:
        plot_timing(timing, out / "figure14.png")
        made["figure14"] = "figure14.png"
    return made


def plot_timing(timing, path):
    if _unchanged(path, timing["median_ms"]):
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(15, 5.5))
    palette = plt.get_cmap("tab20")
    markers = "osd^v<>pPhX*"
    for i, lab in enumerate(timing["methods"]):
        d = timing["median_ms"][lab]
        ns = [n for n in timing["grid"] if str(n) in d]
        ys = [d[str(n)] for n in ns]
        peer = lab in timing["outside_peers"]
        color = "#d62728" if lab == "IPPE+HO" else palette((2 * i + (i // 10)) % 20)
        for ax in axes:
            ax.plot(
                ns,
                ys,
                marker=markers[i % len(markers)],
                ms=4,
                label=lab,
                color=color,
                ls=":" if peer else "-",
                lw=2.4 if lab == "IPPE+HO" else 1.2,
            )
    axes[0].set_yscale("log")
    axes[0].set_xscale("log")
    axes[0].set_title("median time per call (log-log)")
    axes[1].set_title("median time per call, Table 12 methods (RPP-SP off scale)")
    t12 = [m for m in ("IPPE+HO", "HDZh+DLT", "EPnP", "RPnP") if m in timing["median_ms"]]
    if t12:
        axes[1].set_ylim(0, 1.1 * max(max(timing["median_ms"][m].values()) for m in t12))
    for ax in axes:
        ax.set_xlabel("n")
        ax.set_ylabel("ms")
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=7, loc="center left", bbox_to_anchor=(1.02, 0.5))
    fig.suptitle("Paper Figure 14 / Table 12: this run (dotted: outside peers)")
    fig.tight_layout()
    _save(fig, path, timing["median_ms"])
    plt.close(fig)


# --- Document model: blocks rendered to Markdown and HTML ----------------------------------------


class Doc:
    def __init__(self):
        self.blocks = []

    def h(self, level, text, anchor=None):
        self.blocks.append(("h", level, text, anchor))

    def p(self, text):
        self.blocks.append(("p", text))

    def ul(self, items):
        self.blocks.append(("ul", list(items)))

    def table(self, header, rows):
        self.blocks.append(("table", list(header), [list(r) for r in rows]))

    def img(self, src, alt):
        self.blocks.append(("img", src, alt))

    def markdown(self):
        out = []
        for b in self.blocks:
            if b[0] == "h":
                out.append("#" * b[1] + " " + b[2])
            elif b[0] == "p":
                out.append(b[1])
            elif b[0] == "ul":
                out.append("\n".join(f"- {x}" for x in b[1]))
            elif b[0] == "table":

                def cell(x):
                    return str(x).replace("|", "\\|").replace("\n", " ")

                lines = ["| " + " | ".join(cell(x) for x in b[1]) + " |", "|" + "---|" * len(b[1])]
                lines += ["| " + " | ".join(cell(x) for x in r) + " |" for r in b[2]]
                out.append("\n".join(lines))
            elif b[0] == "img":
                out.append(f"![{b[2]}]({b[1]})")
        return "\n\n".join(out) + "\n"

    def html(self, title):
        def inline(s):
            s = html.escape(str(s))
            s = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", s)
            s = re.sub(r"`(.+?)`", r"<code>\1</code>", s)
            return re.sub(r"\[([^\]]+)\]\(#([\w-]+)\)", r'<a href="#\2">\1</a>', s)

        body = []
        for b in self.blocks:
            if b[0] == "h":
                aid = b[3] or re.sub(r"[^a-z0-9]+", "-", b[2].lower()).strip("-")
                body.append(f'<h{b[1]} id="{aid}">{inline(b[2])}</h{b[1]}>')
            elif b[0] == "p":
                body.append(f"<p>{inline(b[1])}</p>")
            elif b[0] == "ul":
                body.append("<ul>" + "".join(f"<li>{inline(x)}</li>" for x in b[1]) + "</ul>")
            elif b[0] == "table":
                head = "".join(f"<th>{inline(x)}</th>" for x in b[1])
                rows = "".join("<tr>" + "".join(f"<td>{inline(x)}</td>" for x in r) + "</tr>" for r in b[2])
                body.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
            elif b[0] == "img":
                body.append(
                    f'<figure><img src="{html.escape(b[1])}" alt="{html.escape(b[2])}">'
                    f"<figcaption>{inline(b[2])}</figcaption></figure>"
                )
        style = (
            "body{font-family:sans-serif;max-width:1400px;margin:2em auto;padding:0 1em;line-height:1.4}"
            "table{border-collapse:collapse;margin:1em 0;font-size:13px}td,th{border:1px solid #ccc;"
            "padding:3px 7px;text-align:right}th{background:#f0f0f0}td:first-child,th:first-child{text-align:left}"
            "img{max-width:100%}figure{margin:1em 0}figcaption{color:#555;font-size:13px}"
        )
        return (
            f'<!DOCTYPE html>\n<html><head><meta charset="utf-8"><title>{html.escape(title)}</title>'
            f"<style>{style}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n"
        )


# --- Report content --------------------------------------------------------------------------------

NOTES = [
    "**Swept grids.** The paper gives only the range of each swept variable; the grids used here are: "
    "E1 σ_I = 0..6 step 1; E2 n = 5, 10, ..., 40; E3 w = 200..400 step 50; E4 σ_M = 0..7; E5 σ_M = 0..5; "
    "E6-E11 n = 8, 10, 15, 20, 25, 30, 40, 50; E12-E25, E28, E29 n = 4..10; E26 n = 8, 10, 15, 20, 30, 40; E27 n = 8, 9, 10.",
    '**Table 8 vs the text.** Section 4.5 says "There are 6 for n = 4 -> 10 (E6-E11) and 6 for n = 8 -> 50 (E12-E17)". '
    "That sentence contradicts sections 4.5.1/4.5.2 and the figures (Figure 2 = E6-E11 = medium-to-large n; Figure 3 = "
    'E12-E17 = small n; "Experiments E12-E17 suggest that IPPE+HO should not be used when n < 6"); in the copy of the '
    "paper used here Table 8 agrees with the figures. We follow the section text and figures: E6-E11 sweep n = 8 -> 50, "
    'E12-E17 sweep n = 4 -> 10. Section 4.5.2 also says E18-E23 "are the same as experiments E6-E11" with w reduced '
    "to 100, yet Table 9 sweeps n = 4 -> 10 (as E12-E17) with its own noise levels; we follow Table 9.",
    "**Pose sampling.** t = d K^-1 [p, 1] (the depth of the model centre is d ~ U(f/2, 2f)); "
    "ψ_max is the first angle at which the angle between the tilted plane normal and the viewing ray through t "
    "reaches 80° (closed form, see simulation.py). A sample is kept if every noise-free point has z > 0 and "
    "projects inside [0, 640) x [0, 480); rejected samples are redrawn (pose and points).",
    "**Ambiguity test (Mode 1).** D = l(H_p) - l(H_a) with Gaussian log-likelihoods of the image points, "
    "i.e. D = (SSE_a - SSE_p) / (2 σ_I²); H_p starts from the ground-truth homography K[r1 r2 t] and is refined by "
    "8 Gauss-Newton steps on the image reprojection error (observed, noisy model and image points); H_a is the "
    "least-squares affine fit. Samples with D < τ_a = 5 are redrawn. **σ_I = 0** (E1's first value): we take the "
    "limit σ_I -> 0, so D = +inf whenever SSE_a > SSE_p (always, for noise-free non-affine data) and every "
    "geometrically valid sample is kept; this matches the paper's remark that σ_I = σ_M = 0 is never ambiguous. "
    "The fraction of valid samples rejected as ambiguous is listed per swept value below.",
    "**Mode 1** evaluates the first candidate each method returns (planarpose sorts candidates by reprojection "
    "error). **Mode 2** evaluates the returned candidate with the lowest rotation error against the ground truth "
    "and reports that candidate's translation error.",
    "**Failures.** A call that raises planarpose.PlanarPoseError (e.g. P3P-Random finding no real solution) is "
    "excluded from that method's statistics and counted; counts are in the CSV/JSON and in the failure table below. "
    "As in the paper, P3P-Random's statistics use only the trials where it returned a solution.",
    "**E1-E5** run both MLGN and STGN for every value (the paper uses STGN in place of MLGN when σ_M > 0); Tables 3-7 "
    "below pool each method's errors over all values of the swept variable.",
    "**GEOMREF** (the gold standard) is computed as section 4.5 defines it, in the harness (refine.py): of every "
    "candidate returned by the compared non-iterative methods of the trial (IPPE+HO, RPP-SP, EPnP, RPnP, HDZh+DLT) "
    "the one with the lowest cost starts a Levenberg-Marquardt refinement of that cost: the ML reprojection error "
    "when σ_M = 0, the symmetric transfer error (reprojection error plus the error of the image points "
    "back-projected onto the model plane) when σ_M > 0. In Mode 2 the other IPPE+HO branch is refined too and the "
    "closer of the two is scored. planarpose's own `geomref` is shown beside it as **GEOMREF (planarpose)**: it "
    "pools only IPPE (HO), HDZh and HDSt (DLT) candidates and always refines the reprojection error, so it can start "
    "in a worse basin than the paper's GEOMREF (notably at n = 4 with random points, where RPnP and RPP-SP are far "
    "better starts than IPPE). The claims use GEOMREF; on σ_M = 0 data the two agree wherever they start from the "
    "same candidate.",
    "**Statistics**: mean, median and sample standard deviation (ddof = 1) of the rotation error (degrees, angle of "
    "R̂ᵀR) and of the relative translation error (%, 100 |t̂ - t| / |t|), per method and swept value.",
    "**Seeding**: every chunk of at most 250 trials draws its samples from SeedSequence([seed, experiment number, "
    "value index, chunk index]), so results do not depend on the number of worker processes.",
]


def _cell(stats, metric, stat):
    return _f(stats[metric][stat])


def _table_pooled_phd(doc, res):
    """Paper Tables 3-7: rows pose method x statistic, columns HE method; best pose method bold."""
    header = ["Pose method", "Statistic"] + [HE_LABEL[h] for h in HE_METHODS]
    rows = []
    pose = [("IPPE", "IPPE"), ("HDZh", "HDZh"), ("HDSt", "HDSt")]
    stats = [
        ("rot", "mean", "R mean (deg)"),
        ("rot", "median", "R median"),
        ("rot", "std", "R std"),
        ("trans", "mean", "t mean (%)"),
        ("trans", "median", "t median"),
        ("trans", "std", "t std"),
    ]
    pooled = res["pooled"]
    for pm, plab in pose:
        for metric, stat, slab in stats:
            row = [plab, slab]
            for h in HE_METHODS:
                lab = f"{pm}+{HE_LABEL[h]}"
                if lab not in pooled:
                    row.append("n/a")
                    continue
                x = pooled[lab][metric][stat]
                peers = [pooled.get(f"{q}+{HE_LABEL[h]}", {}).get(metric, {}).get(stat) for q, _ in pose]
                peers = [y for y in peers if y is not None and math.isfinite(y)]
                best = stat != "std" and peers and x == min(peers)
                row.append(f"**{_f(x)}**" if best else _f(x))
            rows.append(row)
    doc.table(header, rows)


def _table_per_value(doc, res, metric, labels):
    header = [res["sweep"]] + labels
    rows = []
    nonit = [m for m in labels if not m.startswith("GEOMREF")]
    for pv in res["per_value"]:
        means = {m: pv["stats"][m][metric]["mean"] for m in nonit}
        fin = {m: v for m, v in means.items() if v is not None and math.isfinite(v)}
        best = min(fin, key=fin.get) if fin else None
        row = [pv["value"]]
        for m in labels:
            s = pv["stats"][m][metric]
            txt = f"{_f(s['mean'])} / {_f(s['median'])} ± {_f(s['std'], 2)}"
            row.append(f"**{txt}**" if m == best else txt)
        rows.append(row)
    doc.table(header, rows)


def build_report(run_info, results, timing, claims, figures):
    d = Doc()
    d.h(1, "planarpose reproduction of Collins & Bartoli (IJCV 2014), section 4 and section 5.3.1")
    orig = sum(r.get("seconds", 0.0) for r in results.values())
    d.p(
        f"Generated by `planarpose reproduce` on {run_info['date']} — {run_info['trials_text']}, seed "
        f"{run_info['seed']}, {run_info['jobs']} worker process(es); planarpose {run_info['planarpose_version']}, "
        f"code version {run_info['code_version']}; command `planarpose {' '.join(run_info.get('argv', []))}`. "
        f"Computing the simulations took {orig:.0f} s of wall time (sum over experiments, when they were computed) "
        f"and the timing study {timing.get('seconds', 0.0) if timing else 0.0:.0f} s; this invocation took "
        f"{run_info['simulation_seconds']:.0f} s + {run_info.get('timing_seconds', 0):.0f} s "
        f"({run_info['computed_chunks']} chunks computed, the rest read from OUT/cache). Machine: {run_info['machine']}."
    )
    if run_info.get("trials_note"):
        d.p(f"**Trial count.** {run_info['trials_note']}")
    missing = run_info.get("unavailable", {})
    if missing:
        d.h(2, "Methods not available in this build")
        d.p("**These methods could not be run, so every claim and figure that needs them is incomplete:**")
        d.ul([f"{lab}: {why}" for lab, why in missing.items()])
    d.h(2, "Contents")
    d.ul(
        ["[Claims](#claims)", "[The paper's figures, this run](#figures)", "[Notes on the reproduction](#notes)"]
        + [f"[{n}](#{n.lower()})" for n in results]
        + (["[Timing (Table 12, Figure 14)](#timing)"] if timing else [])
    )

    d.h(2, "Claims", "claims")
    d.p(
        "Each claim of sections 4 and 5.3.1, the test applied to this run's numbers, and its status. Thresholds "
        '(fixed before the run): "close to" = within 10 %, "as well as or better" = at most 5 % worse, '
        '"significantly worse" = at least 1.5x, "by far" = at least 3x. **confirmed**: every comparison of the '
        "test holds; **not confirmed**: none does (or the single test fails); **partly confirmed**: some do. The "
        "status is decided on point estimates (means or medians); beside mean comparisons the paired z-score "
        "(mean difference of the two methods on the same trials over its standard error) tells a violation within "
        "sampling noise (|z| < 2) from a real one. With few trials (e.g. --quick) the statuses are noisy."
    )
    counts = {}
    for c in claims:
        counts[c["status"]] = counts.get(c["status"], 0) + 1
    d.p("Summary: " + ", ".join(f"{v} {k}" for k, v in counts.items()) + f" (of {len(claims)}).")
    d.table(
        ["ID", "§", "Claim", "Status", "Measured"],
        [
            [
                c["id"],
                c["section"],
                c["claim"],
                f"**{c['status']}**",
                c["evidence"][:300] + ("…" if len(c["evidence"]) > 300 else ""),
            ]
            for c in claims
        ],
    )
    d.h(3, "Claim details")
    for c in claims:
        items = [
            f"Claim: {c['claim']}",
            f"Test: {c['test']}",
            f"Status: **{c['status']}**",
            f"Measured: {c['evidence']}",
        ]
        if c["violations"]:
            items.append(
                f"Counter-examples ({c['n_violations']} in all; first {len(c['violations'])}): "
                + "; ".join(c["violations"])
            )
        d.p(f"**{c['id']}** (§{c['section']})")
        d.ul(items)

    d.h(2, "The paper's figures, this run", "figures")
    d.p(
        "Composites laid out like the paper's Figures 1-6 (one row per experiment; columns: mean rotation, median "
        "rotation, mean translation, median translation error against the swept variable) and Figure 14. Where a "
        "curve runs far above IPPE+HO and GEOMREF the axis is clipped at 4x their maximum, as the paper clips "
        "(the tables below give every value)."
    )
    captions = {
        1: "Figure 1 (E1-E5): IPPE under five homography estimators against HDZh+DLT and HDSt+DLT",
        2: "Figure 2 (E6-E11, n = 8 -> 50)",
        3: "Figure 3 (E12-E17, n = 4 -> 10)",
        4: "Figure 4 (E18-E23, corners, w = 100)",
        5: "Figure 5 (E24-E29, Mode 2, corners, w = 50)",
        6: "Figure 6 (E6-E8, E18-E20): IPPE+HO against P3P on virtual correspondences",
        14: "Figure 14: median time per call against n",
    }
    for k, cap in captions.items():
        if f"figure{k}" in figures:
            d.img(figures[f"figure{k}"], cap)

    d.h(2, "Notes on the reproduction", "notes")
    d.ul(NOTES)

    cc = run_info.get("cross_checks") or {}
    if cc.get("trials"):
        d.h(3, "Cross-check against OpenCV")
        d.p(
            f"{cc['what']}, {cc['trials']} samples: the best rotations of planarpose's IPPE+HO and OpenCV's IPPE "
            f"differ by at most {cc['max_angle_between_deg']:.2e}° (median {cc['median_angle_between_deg']:.2e}°); "
            f"mean rotation errors {cc['mean_rot_error_planarpose_deg']:.4f}° and {cc['mean_rot_error_opencv_deg']:.4f}°. "
            "IPPE's numbers below are therefore those of the published algorithm as OpenCV also implements it."
        )

    fail_rows = []
    for name, res in results.items():
        for lab in res["methods"]:
            f = res["pooled"][lab]["rot"]["failures"]
            if f:
                tot = f + res["pooled"][lab]["rot"]["count"]
                msg = "; ".join(res.get("failure_messages", {}).get(lab, []))[:160]
                fail_rows.append([name, lab, f, tot, f"{f / tot:.2%}", msg])
    d.h(3, "Method failures")
    if fail_rows:
        d.table(["Experiment", "Method", "Failed", "Trials", "Rate", "Message (first)"], fail_rows)
    else:
        d.p("No method call failed.")

    for name, res in results.items():
        d.h(2, f"{name}", name.lower())
        p = res["params"]
        d.p(
            f"Paper Table {res['table']}, Figure {res['figure']}. Mode {res['mode']}; "
            f"{'four points on the corners, the rest uniform' if res['corners'] else 'points uniform on the square'}; "
            f"f = {p['f']:.0f}, "
            + ", ".join(f"{k} = {p[k]}" for k in ("w", "n", "sigma_i", "sigma_m") if k != res["sweep"])
            + f"; swept: {res['sweep']} = {', '.join(str(v) for v in res['values'])}; {res['trials']} trials per value"
            + ("; from cache" if res.get("from_cache") else f"; computed in {res.get('seconds', 0):.0f} s")
            + "."
        )
        if res.get("unavailable"):
            d.p("**Not run (not available in this build):** " + ", ".join(u["label"] for u in res["unavailable"]))
        if name in figures:
            d.img(figures[name], f"{name}: mean and median rotation and translation error against {res['sweep']}")
        amb = [f"{pv['value']}: {pv['sampling']['ambiguous_fraction_of_valid']:.1%}" for pv in res["per_value"]]
        if res["mode"] == 1:
            d.p("Valid samples rejected as ambiguous (D < 5): " + ", ".join(amb) + ".")
        if name in ("E1", "E2", "E3", "E4", "E5"):
            d.p(
                f"Table {2 + int(name[1:])} of the paper, this run: statistics pooled over the sweep; the lowest "
                "mean/median per HE method in **bold**."
            )
            _table_pooled_phd(d, res)
            labels = _plot_labels(res)
        else:
            labels = [m for m in res["methods"] if m not in P3P_LABELS]
        for metric, title in (("rot", "Rotation error (deg)"), ("trans", "Translation error (%)")):
            d.p(f"{title}, mean / median ± std per swept value; best non-iterative mean in **bold**.")
            _table_per_value(d, res, metric, labels)
        if f"{name}_p3p" in figures:
            d.p("Section 4.6 (Figure 6): IPPE+HO against P3P on virtual correspondences (HO homography), same samples.")
            d.img(figures[f"{name}_p3p"], f"{name}: IPPE+HO vs P3P-Random, P3P-Regular, RPnP-Virtual")
            p3 = ["IPPE+HO"] + [m for m in P3P_LABELS if m in res["methods"]]
            for metric, title in (("rot", "Rotation error (deg)"), ("trans", "Translation error (%)")):
                d.p(f"{title}, mean / median ± std:")
                _table_per_value(d, res, metric, p3)

    if timing:
        d.h(2, "Timing (Table 12, Figure 14)", "timing")
        d.p(
            f"Setup: {timing['setup']}. Times are milliseconds per call, median over configurations, measured in "
            f"one process after the simulations, interleaving the methods in a seeded random order per configuration. "
            f"Load average {timing['loadavg_start']:.2f} at the start and {timing['loadavg_end']:.2f} at the end on "
            f"{timing['cpu_count']} CPUs: the machine is shared, so treat small differences as noise. Every time "
            "includes one Python call into the library's binding."
        )
        labs = timing["methods"]
        own = [m for m in labs if m not in timing["outside_peers"] and "4" in timing["median_ms"][m]]
        if own:
            fastest = min(own, key=lambda m: timing["median_ms"][m]["4"])
            d.p(
                f"The cheapest planarpose call measured ({fastest}, n = 4: "
                f"{timing['median_ms'][fastest]['4'] * 1e3:.2f} µs) bounds the fixed per-call cost of the Python "
                "binding (argument conversion, result objects) from above; for the fast methods that fixed cost is "
                "a large share of the time, which compresses the ratios against the paper's Matlab timings."
            )
        if "figure14" in figures:
            d.img(figures["figure14"], "Figure 14: median time per call against n")
        labs = timing["methods"]
        rows = []
        for n in timing["grid"]:
            rows.append([n] + [_f(timing["median_ms"][m].get(str(n)), 4) for m in labs])
        d.table(["n"] + labs, rows)
        d.p("The paper's Table 12 (ms, Matlab 2012a, Intel i7-3820), for reference:")
        d.table(
            ["n"] + list(PAPER_TABLE12),
            [[n] + [_f(PAPER_TABLE12[m][n]) for m in PAPER_TABLE12] for n in (4, 6, 10, 60, 160, 340, 500, 700)],
        )
        rat = timing_ratios(timing)
        paper_sp = {"EPnP": 6.7, "RPnP": 6.2, "RPP-SP": 75.0, "HDZh+DLT": 1.74}
        d.p("Speed-up of IPPE+HO at n = 4 (other's median time / IPPE+HO's):")
        d.table(
            ["Method", "This run", "Paper"],
            [[m, f"{r:.2f}x", f"{paper_sp.get(m, float('nan')):.2f}x"] for m, r in rat["speedup_at_4"].items()],
        )
        paper_g = {m: PAPER_TABLE12[m][500] / PAPER_TABLE12[m][6] for m in PAPER_TABLE12}
        d.p("Growth time(n = 500) / time(n = 6):")
        d.table(
            ["Method", "This run", "Paper"],
            [
                [m, f"{r:.2f}x", f"{paper_g[m]:.2f}x" if m in paper_g else "-"]
                for m, r in rat["growth_500_over_6"].items()
            ],
        )
        if timing.get("unavailable"):
            d.p("Not timed (not available in this build): " + ", ".join(timing["unavailable"]))
        if timing.get("failures"):
            d.p(
                "Calls that failed during timing (not timed): "
                + "; ".join(f"{m} at n = {', '.join(v)}" for m, v in timing["failures"].items())
            )
    return d


def write_all(out, run_info, results, timing, claims):
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "results.csv", results)
    if timing:
        write_timing_csv(out / "timing.csv", timing)
    write_json(out / "results.json", run_info, results, timing, claims)
    figures = make_figures(out, results, timing)
    doc = build_report(run_info, results, timing, claims, figures)
    (out / "report.md").write_text(doc.markdown())
    (out / "report.html").write_text(doc.html("planarpose reproduction of Collins & Bartoli (2014)"))
    (out / "CLAIMS_TABLE.md").write_text(claims_table(claims, run_info))
    return figures


def claims_table(claims, run_info):
    lines = [
        f"Reproduction of the paper's claims (§4 simulations, §5.3.1 timing) by `planarpose reproduce`, "
        f"{run_info['trials_text']}, seed {run_info['seed']}; tests and numbers in "
        "[docs/reproduction/report.md](docs/reproduction/report.md).",
        "",
        "| ID | § | Claim | Status | Measured |",
        "|---|---|---|---|---|",
    ]
    for c in claims:
        ev = c["evidence"] if len(c["evidence"]) <= 160 else c["evidence"][:157] + "…"
        lines.append(f"| {c['id']} | {c['section']} | {c['claim']} | {c['status']} | {ev.replace('|', '/')} |")
    return "\n".join(lines) + "\n"
