"""Claims of section 5.3.1: the timing study (Table 12, Figure 14).

Judged on the Rust core's times (``timing["rust"]``: every method as this project implements
it, called directly, so the ratios compare algorithms); when the Rust timing could not run, on
the Python calls, with that said in the evidence."""

from __future__ import annotations

from .common import BY_FAR, CONFIRMED, NOT_CONFIRMED, NOT_TESTED, PARTLY, ratio_claim, record, status_of

SECTION = "5.3.1"
#: The paper's Table 12: ms per call, Matlab 2012a on an Intel i7-3820.
PAPER_TABLE12 = {
    "IPPE+HO": {4: 0.150, 6: 0.387, 10: 0.398, 60: 0.420, 160: 0.494, 340: 0.555, 500: 0.602, 700: 0.657},
    "HDZh+DLT": {4: 0.261, 6: 0.497, 10: 0.517, 60: 0.527, 160: 0.605, 340: 0.669, 500: 0.715, 700: 0.771},
    "RPP-SP": {4: 11.101, 6: 14.211, 10: 22.444, 60: 51.260, 160: 138.508, 340: 258.100, 500: 408.362, 700: 483.992},
    "EPnP": {4: 1.012, 6: 0.883, 10: 0.929, 60: 1.024, 160: 1.705, 340: 2.853, 500: 3.760, 700: 4.849},
    "RPnP": {4: 0.940, 6: 0.965, 10: 1.011, 60: 1.475, 160: 2.908, 340: 5.659, 500: 9.205, 700: 13.905},
}
TABLE12 = tuple(PAPER_TABLE12)


def timing_source(timing):
    """(median ms per label and n, grid, a note on where the times come from) of the times the
    claims are judged on: the Rust core's when measured, else the Python calls'."""
    if not timing:
        return None, None, "timing was not run (--no-timing)"
    rust = timing.get("rust") or {}
    if rust.get("median_ms"):
        return rust["median_ms"], [str(n) for n in rust["grid"]], "Rust core"
    py = timing.get("python") or {}
    why = rust.get("unavailable_reason", "not measured")
    return py.get("median_ms"), [str(n) for n in py.get("grid", [])], f"Python calls (Rust timing unavailable: {why})"


def timing_ratios(med):
    """The ratios the paper quotes, measured: speed-ups of IPPE+HO at n = 4 and growth
    time(n = 500) / time(n = 6), from one table of median times."""
    out = {"speedup_at_4": {}, "growth_500_over_6": {}}
    ippe = med.get("IPPE+HO", {})
    for label, d in med.items():
        if label != "IPPE+HO" and "4" in d and "4" in ippe:
            out["speedup_at_4"][label] = d["4"] / ippe["4"]
        if "500" in d and "6" in d:
            out["growth_500_over_6"][label] = d["500"] / d["6"]
    return out


def _need(med, labels):
    miss = [x for x in labels if x not in med]
    return f"method(s) {', '.join(miss)} not timed" if miss else None


def ippe_fastest(ctx, L):
    stmt = "IPPE+HO is the fastest method (of IPPE+HO, HDZh+DLT, RPP-SP, EPnP, RPnP)."
    test = "At every n of the grid, IPPE+HO's median time per call is the lowest of the five Table 12 methods."
    med, grid, src = timing_source(ctx.timing)
    labels = ["IPPE+HO", "HDZh+DLT", *L.others("RPP-SP", "EPnP"), "RPnP"]
    why = src if med is None else _need(med, labels)
    if why:
        return record("T1", SECTION, stmt, test, NOT_TESTED, why)
    fails = []
    for n in grid:
        best = min(labels, key=lambda m: med[m][n])
        if best != "IPPE+HO":
            fails.append(f"n={n}: {best} {med[best][n]:.4g} ms < IPPE+HO {med['IPPE+HO'][n]:.4g} ms")
    evidence = f"{src}: fastest at {len(grid) - len(fails)} of {len(grid)} values of n"
    return record("T1", SECTION, stmt, test, status_of(len(grid), fails), evidence, fails)


def ippe_marginally_faster_than_hdzh(ctx, L):
    stmt = "IPPE+HO is marginally faster than HDZh+DLT."
    test = "At every n, IPPE+HO's median time is lower than HDZh+DLT's (paper's ratio HDZh+DLT / IPPE+HO: 1.17-1.74)."
    med, grid, src = timing_source(ctx.timing)
    why = src if med is None else _need(med, ["IPPE+HO", "HDZh+DLT"])
    if why:
        return record("T2", SECTION, stmt, test, NOT_TESTED, why)
    rs = {n: med["HDZh+DLT"][n] / med["IPPE+HO"][n] for n in grid}
    fails = [f"n={n}: ratio {r:.2f}" for n, r in rs.items() if not r > 1]
    evidence = f"{src}, HDZh+DLT / IPPE+HO: " + ", ".join(f"n={n} {r:.2f}" for n, r in rs.items())
    return record("T2", SECTION, stmt, test, status_of(len(grid), fails), evidence, fails)


def speedups_at_4(ctx, L):
    stmt = "At n = 4 IPPE is about 6.7x faster than EPnP, 6.2x faster than RPnP and 75x faster than RPP-SP."
    test = (
        "Direction: each measured ratio (median time of the other method / IPPE+HO's, n = 4) exceeds 1; "
        "magnitude: within a factor 2 of the paper's ratio. Confirmed if both hold for all three, partly if only "
        "the direction holds, not confirmed otherwise."
    )
    med, _grid, src = timing_source(ctx.timing)
    paper = {L["EPnP"]: 6.7, "RPnP": 6.2, L["RPP-SP"]: 75.0}
    why = src if med is None else _need(med, ["IPPE+HO", *paper])
    if why:
        return record("T3", SECTION, stmt, test, NOT_TESTED, why)
    measured = {o: med[o]["4"] / med["IPPE+HO"]["4"] for o in paper}
    out = ratio_claim("T3", SECTION, stmt, test, measured, paper)
    out["evidence"] = f"{src}, {out['evidence']}"
    return out


def rpp_sp_slowest_by_far(ctx, L):
    stmt = "RPP-SP is by far the slowest method."
    test = f"At every n, RPP-SP's median time is at least {BY_FAR:.0f}x that of every other Table 12 method."
    med, grid, src = timing_source(ctx.timing)
    rpp = L["RPP-SP"]
    labels = ["IPPE+HO", "HDZh+DLT", rpp, L["EPnP"], "RPnP"]
    why = src if med is None else _need(med, labels)
    if why:
        return record("T4", SECTION, stmt, test, NOT_TESTED, why)
    fails, ev = [], []
    for n in grid:
        nxt = max((m for m in labels if m != rpp), key=lambda m: med[m][n])
        r = med[rpp][n] / med[nxt][n]
        ev.append(f"n={n} {r:.1f}x over {nxt}")
        if not r >= BY_FAR:
            fails.append(f"n={n}: {r:.2f}x over {nxt}")
    return record("T4", SECTION, stmt, test, status_of(len(grid), fails), f"{src}: " + "; ".join(ev), fails)


def ippe_slope_lowest(ctx, L):
    stmt = (
        "At n = 500 IPPE is only about 1.5x slower than at n = 6, EPnP and RPnP about 4.3x and 9.6x: IPPE's "
        "slope is considerably lower."
    )
    test = (
        "Direction: the growth ratio time(n = 500) / time(n = 6) of IPPE+HO is lower than those of EPnP and "
        "RPnP; magnitude: IPPE+HO's growth is within a factor 2 of the paper's 1.56x. Confirmed if both hold, "
        "partly if only the direction holds, not confirmed otherwise (as T3). The paper quotes ratios, so they "
        "decide; the absolute slope (time added per point, the figure's reading) is reported beside them."
    )
    med, _grid, src = timing_source(ctx.timing)
    epnp = L["EPnP"]
    why = src if med is None else _need(med, ["IPPE+HO", epnp, "RPnP"])
    if why:
        return record("T5", SECTION, stmt, test, NOT_TESTED, why)
    g = {m: med[m]["500"] / med[m]["6"] for m in ("IPPE+HO", epnp, "RPnP")}
    ok = g["IPPE+HO"] < g[epnp] and g["IPPE+HO"] < g["RPnP"]
    mag = 0.5 <= g["IPPE+HO"] / 1.56 <= 2.0
    fails = ([] if ok else ["IPPE+HO's growth is not the lowest"]) + (
        [] if mag else [f"IPPE+HO's growth {g['IPPE+HO']:.2f}x is not within a factor 2 of 1.56x"]
    )
    status = CONFIRMED if ok and mag else (PARTLY if ok else NOT_CONFIRMED)
    # The figure's reading: time added per point from n = 6 to n = 500, ns.
    slope = {m: (med[m]["500"] - med[m]["6"]) / 494 * 1e6 for m in g}
    paper_slope = {m: (PAPER_TABLE12[m][500] - PAPER_TABLE12[m][6]) / 494 * 1e6 for m in ("IPPE+HO", "EPnP", "RPnP")}
    evidence = (
        f"{src}, growth: IPPE+HO {g['IPPE+HO']:.2f}x (paper 1.56x), {epnp} {g[epnp]:.2f}x (paper 4.26x), "
        f"RPnP {g['RPnP']:.2f}x (paper 9.54x); slope (ns per point): "
        + ", ".join(f"{m} {v:.0f}" for m, v in slope.items())
        + " (paper: "
        + ", ".join(f"{m} {v:.0f}" for m, v in paper_slope.items())
        + ")"
    )
    return record("T5", SECTION, stmt, test, status, evidence, fails)


CLAIMS = (ippe_fastest, ippe_marginally_faster_than_hdzh, speedups_at_4, rpp_sp_slowest_by_far, ippe_slope_lowest)
