"""The document of a reproduction run: claims, figures, notes, departures from the paper, one
section per experiment, and the timing study (Table 12, Figure 14)."""

from __future__ import annotations

import math

from ..claims import PAPER_TABLE12, STATUSES, timing_ratios
from ..experiments import HE_LABEL, HE_METHODS, VARIANTS
from .document import Doc
from .document import fmt_number as _f
from .figures import P3P_LABELS, VARIANT_NOTE, plot_labels

#: Where the real-image study (section 5) is committed, relative to this report.
REAL_REPORT = "real/report.md"

NOTES = [
    "**Baselines.** RPP-SP and EPnP are run twice. **RPP-SP** and **EPnP** are the code the paper ran, from "
    "the RPnP Matlab toolbox that section 4.1 follows: `SP.m` -> `rpp.m` -> `objpose.m` (Lu-Hager-Mjolsness "
    "orthogonal iteration from a weak-perspective start, relative tolerance 1e-5, at most 21 steps, then "
    "Schweighofer-Pinz's second minimum and 21 more steps from each) and `EPnP_planar.m` -> "
    "`efficient_pnp_planar.m` (control points fixed at (1,0,0), (0,1,0), (0,0,0) in model units, no "
    "Gauss-Newton), re-implemented in planarpose as `rpp_sp` and `epnp`. **RPP-SP converged** (`rpp_sp_converged`: "
    "IPPE's Algorithm 1 on the affine fit as the start, iteration to convergence, Levenberg-Marquardt) and "
    "**EPnP+GN** (`epnp_gn`: principal-axis control points, normalised image points, Gauss-Newton on beta) are "
    "this project's stronger versions. Claims are judged on the paper's baselines; every claim that names RPP-SP "
    "or EPnP is also evaluated with the variants (column 'With this project's variants').",
    "**Swept grids.** The paper gives only the range of each swept variable; the grids used here are: "
    "E1 σ_I = 0..6 step 1; E2 n = 5, 10, ..., 40; E3 w = 200..400 step 50; E4 σ_M = 0..7; E5 σ_M = 0..5; "
    "E6-E11 n = 8, 10, 15, 20, 25, 30, 40, 50; E12-E25, E28, E29 n = 4..10; E26 n = 8, 10, 15, 20, 30, 40; E27 n = 8, 9, 10.",
    '**Table 8 vs the text.** Section 4.5 says "There are 6 for n = 4 -> 10 (E6-E11) and 6 for n = 8 -> 50 (E12-E17)". '
    "That sentence contradicts sections 4.5.1/4.5.2 and the figures (Figure 2 = E6-E11 = medium-to-large n; Figure 3 = "
    'E12-E17 = small n; "Experiments E12-E17 suggest that IPPE+HO should not be used when n < 6"); in the copy of the '
    "paper used here Table 8 agrees with the figures. We follow the section text and figures: E6-E11 sweep n = 8 -> 50, "
    'E12-E17 sweep n = 4 -> 10. Section 4.5.2 also says E18-E23 "are the same as experiments E6-E11" with w reduced '
    "to 100, yet Table 9 sweeps n = 4 -> 10 (as E12-E17) with its own noise levels; we follow Table 9.",
    "**Pose sampling.** t = d K^-1 [p, 1] (the depth of the model centre is d ~ U(f/2, 2f)); ψ ~ U(0, ψ_max) with "
    "ψ_max read per sample as the first out-of-plane angle at which the angle between the tilted plane normal and "
    "the viewing ray through t reaches 80° (closed form, see simulation.py). The viewing ray is off the optical axis, "
    "so ψ_max ranges about 54°-106° (measured below, 'Departures'): ψ is the angle to the optical axis, the 80° bound "
    "is on the angle to the viewing ray. A sample is kept if every noise-free point has z > 0 and projects inside "
    "[0, 640) x [0, 480); rejected samples are redrawn (pose and points).",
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
    "As in the paper, P3P-Random's statistics use only the trials where it returned a solution. planarpose's "
    "P3P-Random redraws virtual triangles smaller than 1 % of the model's bounding box (at most 64 draws); the "
    "effect on its failure rate is measured under 'Departures'.",
    "**E1-E5** run both MLGN and STGN for every value (the paper uses STGN in place of MLGN when σ_M > 0); Tables 3-7 "
    "below pool each method's errors over all values of the swept variable.",
    "**GEOMREF** (the gold standard) is computed as section 4.5 defines it (refine.py pools the candidates, the "
    "core's `planarpose.refine_pose` refines): of every "
    "candidate returned by the paper's compared non-iterative methods of the trial (IPPE+HO, RPP-SP, EPnP, RPnP, "
    "HDZh+DLT) the one with the lowest cost starts a Levenberg-Marquardt refinement of that cost: the ML "
    "reprojection error when σ_M = 0, the symmetric transfer error when σ_M > 0 (reprojection error in pixels plus "
    "the distance on the plane between each model point and its image point back-projected by the pose, scaled by "
    "the ratio of the image points' RMS spread to the model's so both terms are in pixels). In Mode 2 the other IPPE+HO branch is refined too "
    "and the closer of the two is scored. planarpose's own `geomref` is shown beside it as **GEOMREF (planarpose)**: "
    "it pools only IPPE (HO), HDZh and HDSt (DLT) candidates and always refines the reprojection error. The claims "
    "use GEOMREF.",
    "**Statistics**: mean, median and sample standard deviation (ddof = 1) of the rotation error (degrees, angle of "
    "R̂ᵀR) and of the relative translation error (%, 100 |t̂ - t| / |t|), per method and swept value.",
    "**Seeding**: every chunk of at most 250 trials draws its samples from SeedSequence([seed, experiment number, "
    "value index, chunk index]), so results do not depend on the number of worker processes.",
]


def _range(ratios: dict) -> str:
    if not ratios:
        return "not measured"
    lo = min(ratios, key=ratios.get)
    hi = max(ratios, key=ratios.get)
    return f"{ratios[lo]:.2f}x ({lo}) to {ratios[hi]:.2f}x ({hi})"


def departures(run_info, results, timing, claims):
    """Every known difference from the paper, each with its measured effect (or why none)."""
    dep = run_info.get("departures") or {}
    variants = dep.get("variants", {})
    by_id = {c["id"]: c for c in claims}
    out = []
    rpp = variants.get("RPP-SP")
    out.append(
        "**RPP-SP re-implemented from the toolbox, not run in Matlab.** `rpp_sp` follows `SP.m`/`rpp.m`/`objpose.m` "
        "(above); it keeps only the real roots of Schweighofer-Pinz's quartic (the toolbox solves it symbolically and "
        "filters the roots by residual and sign tests that can let complex roots through) and returns the second pose "
        "only when it differs from the first. Effect: not measurable without the toolbox; against this project's "
        "converged RPP-SP the toolbox version's pooled mean rotation error is "
        + (_range(rpp["ratios"]) if rpp else "not measured")
        + " (E6-E29), which is what separates the paper's RPP-SP findings (C8, C9, C20) from a converged RPP-SP's "
        "(the claims table's variant column)."
    )
    epnp = variants.get("EPnP")
    out.append(
        "**EPnP re-implemented from the toolbox.** `epnp` follows `EPnP_planar.m`/`efficient_pnp_planar.m`, except: "
        "the model is centred on its centroid (the toolbox uses the coordinates given, which in §4.1 are centred on "
        "the square, so the two differ by the points' mean offset); absolute orientation returns the proper rotation "
        "directly (the toolbox negates an improper one and relies on EPnP_planar.m's mirror test, after scoring N = 1 "
        "against N = 2 with the unrestored pose); the N = 3 solution is omitted (the toolbox computes it only when the "
        "mean reprojection distance exceeds 20 in its input units, normalised coordinates here, which does not occur); "
        "eigenvectors of MᵀM are ranked by their Rayleigh quotients (nalgebra#1109 can mispair eigenvalues, which picked "
        "a non-null vector on large-unit models). Effect: not measurable without the toolbox; against EPnP+GN the "
        "toolbox version's pooled mean rotation error is " + (_range(epnp["ratios"]) if epnp else "not measured") + "."
    )
    geo = dep.get("geomref")
    out.append(
        "**GEOMREF by Levenberg-Marquardt** (damped Gauss-Newton) from the lowest-cost candidate of the paper's five "
        "compared methods, where the paper says Gauss-Newton: the same minimum whenever Gauss-Newton converges. "
        "The paper does not say how the symmetric transfer error (σ_M > 0) weighs its image term (pixels) against "
        "its model term (model units); this run uses the core's definition, the model term scaled by the ratio of "
        "the image points' RMS spread to the model's. "
        "planarpose's own geomref (three-method pool, reprojection error only) over this GEOMREF, pooled mean "
        "rotation error: " + _range(geo or {}) + "."
    )
    psi = dep.get("psi")
    if psi:
        out.append(
            f"**ψ's range.** ψ_max is read per sample as the first angle at which the tilt to the viewing ray "
            f"reaches 80° (not a fixed 80°): over {200000} draws ψ_max spans {psi['psi_max_deg'][0]:.1f}°-"
            f"{psi['psi_max_deg'][2]:.1f}° (median {psi['psi_max_deg'][1]:.1f}°, above 80° in "
            f"{psi['psi_max_above_80']:.0%} of draws). Effect: of {psi['kept']} kept E7-like samples, "
            f"{psi['kept_psi_above_80']:.1%} are tilted more than 80° from the optical axis (at most "
            f"{psi['kept_psi_max_deg']:.1f}°); reading ψ_max = 80° would have excluded exactly those."
        )
    p3p = dep.get("p3p_random")
    if p3p:
        out.append(
            f"**P3P-Random's area filter.** Virtual triangles below 1 % of the bounding box are redrawn. Effect on "
            f"{p3p['trials']} E7-like samples: no solution in {p3p['no_solution_with_filter']:.2%} of calls with the "
            f"filter, {p3p['no_solution_without_filter']:.2%} without it (one uniform triangle, same HO homography, "
            f"raw P3P); {p3p['triangles_below_1pct']:.1%} of uniform triangles fall below the filter. The paper's "
            "3-4 % (C27) is not reached either way."
        )
    if timing:
        t3 = by_id.get("T3", {})
        out.append(
            "**Timing in Rust, not Matlab.** Table 12's claims are judged on this project's Rust implementation of "
            "every method, single thread (the paper: Matlab 2012a, the authors' code, our IPPE). The paper's RPP-SP "
            "time is dominated by the toolbox solving the quartic symbolically (`syms`/`solve`/`vpa` in "
            "`getRotationY_wrtT.m`), which no algorithm timing reproduces. Effect: " + t3.get("evidence", "n/a") + "."
        )
    out.append(
        "**Swept grids and sample counts** are our choice where the paper gives only ranges (see Notes); 5000 "
        "trials per swept value as the paper. Effect: none on the claims' direction; the per-value statistics "
        "carry their paired z-scores."
    )
    out.append(
        "**Homography at n = 4.** HO and DLT both reduce to the exact four-point homography at n = 4 (as the paper "
        "does in its timing); the estimate is the same as the iterative estimators' for exactly determined data. "
        "Effect: none (the homography through four points is unique)."
    )
    return out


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


def table_per_value(doc, res, metric, labels, sweep_label=None):
    """mean / median ± std per swept value and method; the best non-GEOMREF mean in bold."""
    header = [sweep_label or res["sweep"]] + labels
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


def claims_section(d, claims, intro):
    """The claims table (paper's baselines, and the variants' outcome) and the details."""
    d.p(intro)
    counts = {s: 0 for s in STATUSES}
    for c in claims:
        counts[c["status"]] = counts.get(c["status"], 0) + 1
    d.p("Summary: " + ", ".join(f"{v} {k}" for k, v in counts.items() if v) + f" (of {len(claims)}).")
    has_variant = any("variant" in c for c in claims)
    header = ["ID", "§", "Claim", "Status", "Measured"] + (["With this project's variants"] if has_variant else [])
    rows = []
    for c in claims:
        row = [c["id"], c["section"], c["claim"], f"**{c['status']}**", _short(c["evidence"], 300)]
        if has_variant:
            v = c.get("variant")
            row.append(f"{v['status']}: {_short(v['evidence'], 140)}" if v else "—")
        rows.append(row)
    d.table(header, rows)
    d.h(3, "Claim details")
    for c in claims:
        items = [
            f"Claim: {c['claim']}",
            f"Test: {c['test']}",
            f"Status: **{c['status']}**",
            f"Measured: {c['evidence']}",
        ]
        if c.get("variant"):
            v = c["variant"]
            names = ", ".join(f"{b} as {a}" for a, b in v["labels"].items())
            items.append(f"With this project's variants ({names}): **{v['status']}**; {v['evidence']}")
        if c["violations"]:
            items.append(
                f"Counter-examples ({c['n_violations']} in all; first {len(c['violations'])}): "
                + "; ".join(c["violations"])
            )
        d.p(f"**{c['id']}** (§{c['section']})")
        d.ul(items)


def _short(text, limit):
    return text[:limit] + ("…" if len(text) > limit else "")


CLAIMS_INTRO = (
    "Each claim of sections 4 and 5.3.1, the test applied to this run's numbers, and its status, judged on the "
    "methods the paper compared (RPP-SP and EPnP as the RPnP toolbox runs them). Thresholds (fixed before the run): "
    '"close to" = within 10 %, "as well as or better" = at most 5 % worse, "significantly" = at least 1.5x, '
    '"by far" = at least 3x, differences under 1 % = "no measurable difference". **confirmed**: every comparison '
    "of the test holds; **not confirmed**: none does (or the single test fails); **partly confirmed**: some do. The "
    "status is decided on point estimates (means or medians); beside mean comparisons the paired z-score (mean "
    "difference of the two methods on the same trials over its standard error) tells a violation within sampling "
    "noise (|z| < 2) from a real one. The last column reruns the test with this project's RPP-SP converged and "
    "EPnP+GN in place of the toolbox's. With few trials (e.g. --quick) the statuses are noisy."
)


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
    d.p(
        f"Section 5 (real images: Table 11, Figures 8, 10, 11) is reproduced by `planarpose study`; the committed "
        f"study is [docs/reproduction/real]({REAL_REPORT})."
    )
    missing = run_info.get("unavailable", {})
    if missing:
        d.h(2, "Methods not available in this build")
        d.p("**These methods could not be run, so every claim and figure that needs them is incomplete:**")
        d.ul([f"{lab}: {why}" for lab, why in missing.items()])
    d.h(2, "Contents")
    d.ul(
        [
            "[Claims](#claims)",
            "[The paper's figures, this run](#figures)",
            "[Notes on the reproduction](#notes)",
            "[Departures from the paper](#departures)",
        ]
        + [f"[{n}](#{n.lower()})" for n in results]
        + (["[Timing (Table 12, Figure 14)](#timing)"] if timing else [])
    )

    d.h(2, "Claims", "claims")
    claims_section(d, claims, CLAIMS_INTRO)

    d.h(2, "The paper's figures, this run", "figures")
    d.p(
        "Composites laid out like the paper's Figures 1-6 (one row per experiment; columns: mean rotation, median "
        "rotation, mean translation, median translation error against the swept variable) and Figure 14. Where a "
        "curve runs far above IPPE+HO and GEOMREF the axis is clipped at 4x their maximum, as the paper clips "
        f"(the tables below give every value). {VARIANT_NOTE}."
    )
    captions = {
        1: "Figure 1 (E1-E5): IPPE under five homography estimators against HDZh+DLT and HDSt+DLT",
        2: "Figure 2 (E6-E11, n = 8 -> 50)",
        3: "Figure 3 (E12-E17, n = 4 -> 10)",
        4: "Figure 4 (E18-E23, corners, w = 100)",
        5: "Figure 5 (E24-E29, Mode 2, corners, w = 50)",
        6: "Figure 6 (E6-E8, E18-E20): IPPE+HO against P3P on virtual correspondences",
        14: "Figure 14: median time per call against n (left: Rust core; right: Python calls and outside peers)",
    }
    for k, cap in captions.items():
        if f"figure{k}" in figures:
            d.img(figures[f"figure{k}"], cap)

    d.h(2, "Notes on the reproduction", "notes")
    d.ul(NOTES)

    d.h(2, "Departures from the paper", "departures")
    d.p("Every known difference between this reproduction and the paper's experiments, with its measured effect.")
    d.ul(departures(run_info, results, timing, claims))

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
        _experiment_section(d, name, res, figures)
    if timing:
        _timing_section(d, timing, figures)
    return d


def _experiment_section(d, name, res, figures):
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
        labels = plot_labels(res)
    else:
        labels = [m for m in res["methods"] if m not in P3P_LABELS]
    for metric, title in (("rot", "Rotation error (deg)"), ("trans", "Translation error (%)")):
        d.p(f"{title}, mean / median ± std per swept value; best non-iterative mean in **bold**.")
        table_per_value(d, res, metric, labels)
    if f"{name}_p3p" in figures:
        d.p("Section 4.6 (Figure 6): IPPE+HO against P3P on virtual correspondences (HO homography), same samples.")
        d.img(figures[f"{name}_p3p"], f"{name}: IPPE+HO vs P3P-Random, P3P-Regular, RPnP-Virtual")
        p3 = ["IPPE+HO"] + [m for m in P3P_LABELS if m in res["methods"]]
        for metric, title in (("rot", "Rotation error (deg)"), ("trans", "Translation error (%)")):
            d.p(f"{title}, mean / median ± std:")
            table_per_value(d, res, metric, p3)
        sols = [
            f"{pv['value']}: "
            + ", ".join(f"{k}→{c}" for k, c in enumerate(pv["stats"]["P3P-Regular"]["solutions"]) if c)
            for pv in res["per_value"]
            if "P3P-Regular" in pv["stats"] and "solutions" in pv["stats"]["P3P-Regular"]
        ]
        if sols:
            d.p(
                "P3P-Regular, trials by number of candidates returned (candidates→trials) per n: "
                + "; ".join(sols)
                + "."
            )


#: The column order of Table 12: the paper's five (toolbox baselines), then this project's variants.
TABLE12_COLUMNS = ("IPPE+HO", "HDZh+DLT", "RPP-SP", "EPnP", "RPnP") + tuple(s.label for s in VARIANTS.values())


def _timing_section(d, timing, figures):
    d.h(2, "Timing (Table 12, Figure 14)", "timing")
    d.p(
        f"Setup: {timing['setup']}. {timing['cpu_count']} CPUs; the machine is shared, so treat small differences as noise."
    )
    if "figure14" in figures:
        d.img(figures["figure14"], "Figure 14: median time per call against n (left: Rust core; right: Python calls)")
    rust = timing.get("rust") or {}
    paper_sp = {"EPnP": 6.7, "RPnP": 6.2, "RPP-SP": 75.0, "HDZh+DLT": 1.74}
    paper_g = {m: PAPER_TABLE12[m][500] / PAPER_TABLE12[m][6] for m in PAPER_TABLE12}
    if rust.get("median_ms"):
        med = rust["median_ms"]
        cols = [m for m in TABLE12_COLUMNS if m in med]
        d.h(3, "Table 12, this project's implementation of every method (Rust core)")
        d.p(
            f"{rust['setup']}. Milliseconds per call, median over configurations. Every column is this project's "
            "implementation (RPP-SP and EPnP: the toolbox's algorithms as re-implemented here; the paper timed the "
            "authors' Matlab code). The ratios below are between algorithms, free of call overhead; the claims T1-T5 "
            "are judged on this table."
        )
        d.table(
            ["n"] + [f"{c} (this project)" for c in cols],
            [[n] + [_f(med[m].get(str(n)), 4) for m in cols] for n in timing["grid"]],
        )
        rat = timing_ratios(med)
        d.p("Speed-up of IPPE+HO at n = 4 (other's median time / IPPE+HO's), Rust core:")
        d.table(
            ["Method", "This run", "Paper"],
            [
                [m, f"{r:.2f}x", f"{paper_sp[m]:.2f}x" if m in paper_sp else "-"]
                for m, r in rat["speedup_at_4"].items()
                if m in cols
            ],
        )
        d.p("Growth time(n = 500) / time(n = 6), Rust core:")
        d.table(
            ["Method", "This run", "Paper"],
            [
                [m, f"{r:.2f}x", f"{paper_g[m]:.2f}x" if m in paper_g else "-"]
                for m, r in rat["growth_500_over_6"].items()
                if m in cols
            ],
        )
        others = [m for m in rust.get("methods", []) if m not in cols]
        if others:
            d.p("The other methods and the homography estimators alone, Rust core (ms):")
            d.table(["n"] + others, [[n] + [_f(med[m].get(str(n)), 4) for m in others] for n in timing["grid"]])
    else:
        d.p(f"**The Rust core timing was not measured:** {rust.get('unavailable_reason', 'unknown reason')}.")
    d.p("The paper's Table 12 (ms, Matlab 2012a, Intel i7-3820, the authors' code; IPPE: the paper's own Matlab):")
    d.table(
        ["n"] + list(PAPER_TABLE12),
        [[n] + [_f(PAPER_TABLE12[m][n]) for m in PAPER_TABLE12] for n in (4, 6, 10, 60, 160, 340, 500, 700)],
    )
    py = timing.get("python") or {}
    if py.get("median_ms"):
        d.h(3, "From Python: planarpose's binding and the outside peers")
        labs = py["methods"]
        d.p(
            f"{py['setup']}; load average {py['loadavg_start']:.2f} at the start and {py['loadavg_end']:.2f} at the "
            "end. planarpose columns are this project's implementations through its Python binding (each time "
            "includes the per-call conversion of arguments and results); the OpenCV and PoseLib columns are those "
            "libraries' own implementations through their Python bindings. What a Python user pays; not a "
            "comparison of algorithms."
        )
        peers = set(py.get("outside_peers", []))
        d.table(
            ["n"] + [f"{m} ({'peer' if m in peers else 'planarpose'})" for m in labs],
            [[n] + [_f(py["median_ms"][m].get(str(n)), 4) for m in labs] for n in timing["grid"]],
        )
        if py.get("failures"):
            d.p(
                "Calls that failed during the Python timing (not timed): "
                + "; ".join(f"{m} at n = {', '.join(v)}" for m, v in py["failures"].items())
            )
    if timing.get("unavailable"):
        d.p("Not timed (not available in this build): " + ", ".join(timing["unavailable"]))


def claims_table(claims, run_info):
    """The README's claims table (Markdown)."""
    lines = [
        f"Reproduction of the paper's claims (§4 simulations, §5.3.1 timing) by `planarpose reproduce`, "
        f"{run_info['trials_text']}, seed {run_info['seed']}; judged on the paper's baselines (RPP-SP, EPnP as the "
        "RPnP toolbox runs them), with the outcome for this project's RPP-SP converged / EPnP+GN where a claim "
        "names them; tests and numbers in [docs/reproduction/report.md](docs/reproduction/report.md).",
        "",
        "| ID | § | Claim | Status | Measured | With RPP-SP converged / EPnP+GN |",
        "|---|---|---|---|---|---|",
    ]
    for c in claims:
        ev = _short(c["evidence"], 157)
        v = c.get("variant")
        var = f"{v['status']}" if v else "—"
        lines.append(f"| {c['id']} | {c['section']} | {c['claim']} | {c['status']} | {ev.replace('|', '/')} | {var} |")
    return "\n".join(lines) + "\n"
