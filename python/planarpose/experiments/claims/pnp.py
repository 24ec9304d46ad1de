"""Claims of section 4.5: IPPE+HO against the PnP methods (E6-E29, Figures 2-5).

Every test names the compared methods through a label map ``L`` (the paper's label -> the label
measured), so the registry can rerun it with this project's variants of RPP-SP and EPnP."""

from __future__ import annotations

from .common import (
    AS_GOOD,
    CLOSE,
    CONFIRMED,
    NOT_CONFIRMED,
    NOT_TESTED,
    SIGNIF,
    Comparison,
    compare_every,
    every_claim,
    fmt,
    record,
    status_of,
)

E6_11 = [f"E{k}" for k in range(6, 12)]
E9_11 = ["E9", "E10", "E11"]
E12_17 = [f"E{k}" for k in range(12, 18)]
E18_23 = [f"E{k}" for k in range(18, 24)]
E24_29 = [f"E{k}" for k in range(24, 30)]


def _others(L):
    """The non-iterative methods other than IPPE+HO, as measured."""
    return L.others("RPP-SP", "EPnP", "RPnP", "HDZh+DLT")


# ---- section 4.5.1: E6-E11, n = 8 -> 50 ---------------------------------------------------------


def ippe_best_in_rotation_medium_n(ctx, L):
    return every_claim(
        ctx,
        "C7",
        "4.5.1",
        "E6-E11: across all conditions IPPE+HO is the best method in rotation (excluding GEOMREF).",
        "At every n of E6-E11, IPPE+HO's mean rotation error is lower than that of RPP-SP, EPnP, RPnP and HDZh+DLT.",
        E6_11,
        "IPPE+HO",
        _others(L),
    )


def rpp_sp_mean_above_ippe(ctx, L):
    return every_claim(
        ctx,
        "C8",
        "4.5.1",
        "E6-E11: RPP-SP's mean rotation error remains larger than IPPE+HO's.",
        "At every n of E6-E11, IPPE+HO's mean rotation error is lower than RPP-SP's.",
        E6_11,
        "IPPE+HO",
        [L["RPP-SP"]],
    )


def rpp_sp_median_approaches_ippe(ctx, L):
    return every_claim(
        ctx,
        "C9",
        "4.5.1",
        "E6-E11: in median rotation error RPP-SP approaches but never exceeds IPPE+HO.",
        "At every n of E6-E11, IPPE+HO's median rotation error is at most RPP-SP's (we read 'exceeds' as 'does better').",
        E6_11,
        "IPPE+HO",
        [L["RPP-SP"]],
        stat="median",
        factor=1.0 + 1e-12,
    )


def ippe_close_to_geomref_beyond_15(ctx, L):
    stmt = "E6-E11: beyond n = 15 the performance of IPPE+HO is very close to GEOMREF (gains of refinement very small)."
    test = (
        f"At every n > 15 of E6-E11, IPPE+HO's mean and median rotation and translation errors are each at most "
        f"{CLOSE:.2f}x GEOMREF's (confirmed only if both the means and the medians hold)."
    )
    why = ctx.missing(E6_11, ["IPPE+HO", "GEOMREF"])
    if why:
        return record("C10", "4.5.1", stmt, test, NOT_TESTED, why)
    by_stat, ratios = {}, {}
    for stat in ("mean", "median"):
        c = Comparison()
        for metric in ("rot", "trans"):
            c += compare_every(ctx, E6_11, "IPPE+HO", ["GEOMREF"], metric, stat, cond=lambda v: v > 15, factor=CLOSE)
        by_stat[stat] = c
        ratios[stat] = [
            ctx.stat(e, "IPPE+HO", vi, "rot", stat) / ctx.stat(e, "GEOMREF", vi, "rot", stat)
            for e in E6_11
            for vi, v in enumerate(ctx.values(e))
            if v > 15
        ]
    fails = [f"mean: {f}" for f in by_stat["mean"].fails] + [f"median: {f}" for f in by_stat["median"].fails]
    checked = by_stat["mean"].checked + by_stat["median"].checked
    evidence = "; ".join(
        f"{stat}s: {c.checked - len(c.fails)} of {c.checked} hold, IPPE+HO/GEOMREF rotation ratio for n > 15 "
        f"{min(ratios[stat]):.3f}-{max(ratios[stat]):.3f}"
        for stat, c in by_stat.items()
    )
    return record("C10", "4.5.1", stmt, test, status_of(checked, fails), evidence, fails)


def rpnp_behind_in_translation(ctx, L):
    stmt = "E6-E11: RPnP performs behind IPPE+HO and RPP-SP in translation for all experiments."
    test = "At every n of E6-E11, RPnP's mean translation error is higher than IPPE+HO's and than RPP-SP's."
    why = ctx.missing(E6_11, ["IPPE+HO", L["RPP-SP"], "RPnP"])
    if why:
        return record("C11", "4.5.1", stmt, test, NOT_TESTED, why)
    c = compare_every(ctx, E6_11, "IPPE+HO", ["RPnP"], "trans")
    c += compare_every(ctx, E6_11, L["RPP-SP"], ["RPnP"], "trans")
    return record("C11", "4.5.1", stmt, test, c.status, c.evidence(), c.fails)


def ippe_rpp_sp_translation_tie_under_model_noise(ctx, L):
    stmt = "E9-E11: negligible difference between IPPE+HO and RPP-SP in translation when model noise increases."
    test = f"At every n of E9-E11, IPPE+HO's and RPP-SP's mean translation errors differ by at most {CLOSE - 1:.0%} (ratio in [1/{CLOSE:.2f}, {CLOSE:.2f}])."
    rpp = L["RPP-SP"]
    why = ctx.missing(E9_11, ["IPPE+HO", rpp])
    if why:
        return record("C12", "4.5.1", stmt, test, NOT_TESTED, why)
    fails, rs = [], []
    for e in E9_11:
        for vi, v in enumerate(ctx.values(e)):
            r = ctx.stat(e, "IPPE+HO", vi, "trans") / ctx.stat(e, rpp, vi, "trans")
            rs.append(r)
            if not (1 / CLOSE <= r <= CLOSE):
                fails.append(f"{e} n={v}: ratio {r:.3f}")
    evidence = f"{len(rs) - len(fails)} of {len(rs)} hold; ratios {min(rs):.3f}-{max(rs):.3f}"
    return record("C12", "4.5.1", stmt, test, status_of(len(rs), fails), evidence, fails)


def rpnp_is_next_best(ctx, L):
    stmt = "E6-E11: there is a clear improvement with respect to the next best non-iterative method (RPnP)."
    test = (
        "At every n of E6-E11, RPnP's mean rotation error is the lowest of the non-iterative methods other than "
        "IPPE+HO (RPnP lower than RPP-SP, EPnP and HDZh+DLT); the improvement itself is C7."
    )
    return every_claim(ctx, "C29", "4.5.1", stmt, test, E6_11, "RPnP", L.others("RPP-SP", "EPnP", "HDZh+DLT"))


def others_gain_from_refinement(ctx, L):
    stmt = (
        "E6-E11: beyond n = 15 refining IPPE+HO with GEOMREF gains very little; the same cannot be said in all "
        "experiments for the other methods."
    )
    test = (
        f"For n > 15 of E6-E11: IPPE+HO's mean rotation error stays within {CLOSE:.2f}x GEOMREF's (C10), while "
        f"each of RPP-SP, EPnP, RPnP and HDZh+DLT exceeds {CLOSE:.2f}x GEOMREF's in at least one experiment. "
        "Confirmed if all four do, partly if some do, not confirmed if none does."
    )
    methods = _others(L)
    why = ctx.missing(E6_11, ["IPPE+HO", "GEOMREF", *methods])
    if why:
        return record("C30", "4.5.1", stmt, test, NOT_TESTED, why)
    worst = {}
    for m in ["IPPE+HO", *methods]:
        worst[m] = max(
            ctx.stat(e, m, vi) / ctx.stat(e, "GEOMREF", vi)
            for e in E6_11
            for vi, v in enumerate(ctx.values(e))
            if v > 15
        )
    gaining = [m for m in methods if worst[m] > CLOSE]
    fails = [f"{m}: within {worst[m]:.3f}x of GEOMREF everywhere" for m in methods if m not in gaining]
    status = status_of(len(methods), fails)
    evidence = "largest mean rotation error over GEOMREF's for n > 15: " + ", ".join(
        f"{m} {r:.3f}x" for m, r in worst.items()
    )
    return record("C30", "4.5.1", stmt, test, status, evidence, fails)


# ---- section 4.5.2: E12-E17, n = 4 -> 10 ---------------------------------------------------------


def ippe_best_in_rotation_small_n(ctx, L):
    return every_claim(
        ctx,
        "C13",
        "4.5.2",
        "E12-E17: for n >= 6 IPPE+HO is the best method in rotation across all conditions (excluding GEOMREF).",
        "At every n >= 6 of E12-E17, IPPE+HO's mean rotation error is lower than RPP-SP's, EPnP's, RPnP's and HDZh+DLT's.",
        E12_17,
        "IPPE+HO",
        _others(L),
        cond=lambda v: v >= 6,
    )


def ippe_as_good_as_rpp_sp_translation_small_n(ctx, L):
    return every_claim(
        ctx,
        "C14",
        "4.5.2",
        "E12-E17: for n >= 6 IPPE+HO performs as well as or better than RPP-SP in translation.",
        f"At every n >= 6 of E12-E17, IPPE+HO's mean translation error is at most {AS_GOOD:.2f}x RPP-SP's.",
        E12_17,
        "IPPE+HO",
        [L["RPP-SP"]],
        metric="trans",
        cond=lambda v: v >= 6,
        factor=AS_GOOD,
    )


def ippe_outperformed_at_4(ctx, L):
    stmt = "E12-E17 (random points): for n = 4 IPPE+HO is outperformed by RPnP and RPP-SP."
    test = "At n = 4 in each of E12-E17, RPnP's and RPP-SP's mean rotation errors are both lower than IPPE+HO's."
    rpp = L["RPP-SP"]
    why = ctx.missing(E12_17, ["IPPE+HO", "RPnP", rpp])
    if why:
        return record("C15", "4.5.2", stmt, test, NOT_TESTED, why)
    fails, ev, k = [], [], 0
    for e in E12_17:
        vi = ctx.values(e).index(4)
        xi = ctx.stat(e, "IPPE+HO", vi)
        for o in ("RPnP", rpp):
            k += 1
            xo = ctx.stat(e, o, vi)
            if not xo < xi:
                fails.append(f"{e}: {o} {fmt(xo)} vs IPPE+HO {fmt(xi)}")
        ev.append(f"{e} IPPE+HO {fmt(xi)}, RPnP {fmt(ctx.stat(e, 'RPnP', vi))}, {rpp} {fmt(ctx.stat(e, rpp, vi))}")
    return record(
        "C15", "4.5.2", stmt, test, status_of(k, fails), "mean rotation error at n = 4 (deg): " + "; ".join(ev), fails
    )


def ippe_much_worse_at_4_than_5(ctx, L):
    stmt = "E12-E17: the performance of IPPE+HO is significantly worse at n = 4 than at n = 5."
    test = f"In each of E12-E17, IPPE+HO's mean rotation error at n = 4 is at least {SIGNIF}x that at n = 5."
    why = ctx.missing(E12_17, ["IPPE+HO"])
    if why:
        return record("C16", "4.5.2", stmt, test, NOT_TESTED, why)
    fails, ev = [], []
    for e in E12_17:
        v = ctx.values(e)
        r = ctx.stat(e, "IPPE+HO", v.index(4)) / ctx.stat(e, "IPPE+HO", v.index(5))
        ev.append(f"{e} {r:.2f}x")
        if not r >= SIGNIF:
            fails.append(f"{e}: {r:.2f}x")
    return record("C16", "4.5.2", stmt, test, status_of(6, fails), "ratios n=4 / n=5: " + ", ".join(ev), fails)


def rpnp_gap_grows_with_model_noise(ctx, L):
    stmt = "E15-E17: at n = 4 the gap between RPnP and GEOMREF is larger for larger sigma_M."
    test = (
        "Two readings of 'gap' at n = 4, E15 (sigma_M 0.5) -> E16 (3) -> E17 (8): the absolute gap (RPnP's mean "
        "rotation error minus GEOMREF's, degrees) and the ratio (RPnP's over GEOMREF's). The paper's Figure 3 "
        "plots absolute errors, so the claim is judged on the absolute gap, which must increase strictly; the "
        "ratio is reported beside it."
    )
    exps = ["E15", "E16", "E17"]
    why = ctx.missing(exps, ["RPnP", "GEOMREF"])
    if why:
        return record("C17", "4.5.2", stmt, test, NOT_TESTED, why)
    at4 = {e: ctx.values(e).index(4) for e in exps}
    gaps = [ctx.stat(e, "RPnP", at4[e]) - ctx.stat(e, "GEOMREF", at4[e]) for e in exps]
    ratios = [ctx.stat(e, "RPnP", at4[e]) / ctx.stat(e, "GEOMREF", at4[e]) for e in exps]
    grows = gaps[0] < gaps[1] < gaps[2]
    ratio_grows = ratios[0] < ratios[1] < ratios[2]
    evidence = (
        "absolute gap (deg) E15, E16, E17: "
        + ", ".join(fmt(g) for g in gaps)
        + f" ({'increasing' if grows else 'not increasing'}); ratio: "
        + ", ".join(f"{r:.3f}" for r in ratios)
        + f" ({'increasing' if ratio_grows else 'falling' if ratios[0] > ratios[1] > ratios[2] else 'not monotone'})"
    )
    return record(
        "C17",
        "4.5.2",
        stmt,
        test,
        CONFIRMED if grows else NOT_CONFIRMED,
        evidence,
        [] if grows else ["the absolute gap does not increase strictly"],
    )


# ---- section 4.5.2: E18-E23, corners -------------------------------------------------------------


def ippe_significantly_beats_rpnp_corners(ctx, L):
    stmt = "E18-E23 (corners): IPPE+HO significantly outperforms RPnP in rotation and translation for all n."
    test = (
        f"'Significantly' as everywhere in this report: at every n of E18-E23, RPnP's mean rotation error and its "
        f"mean translation error are each at least {SIGNIF}x IPPE+HO's. The merely 'lower' reading is reported "
        "beside it (and is C19 for translation)."
    )
    why = ctx.missing(E18_23, ["IPPE+HO", "RPnP"])
    if why:
        return record("C18", "4.5.2", stmt, test, NOT_TESTED, why)
    strict, lower = Comparison(), Comparison()
    for metric in ("rot", "trans"):
        strict += compare_every(ctx, E18_23, "IPPE+HO", ["RPnP"], metric, factor=1 / SIGNIF)
        lower += compare_every(ctx, E18_23, "IPPE+HO", ["RPnP"], metric)
    ratios = [
        ctx.stat(e, "RPnP", vi, m) / ctx.stat(e, "IPPE+HO", vi, m)
        for m in ("rot", "trans")
        for e in E18_23
        for vi in range(len(ctx.values(e)))
    ]
    evidence = (
        f"{strict.checked - len(strict.fails)} of {strict.checked} comparisons hold at {SIGNIF}x; "
        f"RPnP/IPPE+HO ratios {min(ratios):.2f}-{max(ratios):.2f}; merely lower: "
        f"{lower.checked - len(lower.fails)} of {lower.checked}"
    )
    return record("C18", "4.5.2", stmt, test, strict.status, evidence, strict.fails)


def ippe_beats_rpnp_translation_corners(ctx, L):
    return every_claim(
        ctx,
        "C19",
        "4.5.2",
        "E18-E23 (corners): IPPE+HO outperforms RPnP in translation for all n.",
        "At every n of E18-E23, IPPE+HO's mean translation error is lower than RPnP's.",
        E18_23,
        "IPPE+HO",
        ["RPnP"],
        metric="trans",
    )


def ippe_beats_rpp_sp_rotation_corners(ctx, L):
    return every_claim(
        ctx,
        "C20",
        "4.5.2",
        "E18-E23: with respect to rotation, RPP-SP is consistently outperformed by IPPE+HO.",
        "At every n of E18-E23, IPPE+HO's mean rotation error is lower than RPP-SP's.",
        E18_23,
        "IPPE+HO",
        [L["RPP-SP"]],
    )


def ippe_as_good_as_rpp_sp_translation_corners(ctx, L):
    return every_claim(
        ctx,
        "C21",
        "4.5.2",
        "E18-E23: in translation IPPE+HO performs at least as well as RPP-SP.",
        f"At every n of E18-E23, IPPE+HO's mean translation error is at most {AS_GOOD:.2f}x RPP-SP's.",
        E18_23,
        "IPPE+HO",
        [L["RPP-SP"]],
        metric="trans",
        factor=AS_GOOD,
    )


def rpp_sp_next_best_corners(ctx, L):
    return every_claim(
        ctx,
        "C31",
        "4.5.2",
        "E18-E23 (corners): the next best performing method (after IPPE+HO) is RPP-SP.",
        "At every n of E18-E23, RPP-SP's mean rotation error is lower than RPnP's, EPnP's and HDZh+DLT's.",
        E18_23,
        L["RPP-SP"],
        L.others("RPnP", "EPnP", "HDZh+DLT"),
    )


# ---- section 4.5.3: E24-E29, Mode 2 --------------------------------------------------------------


def ippe_best_in_rotation_mode2(ctx, L):
    return every_claim(
        ctx,
        "C22",
        "4.5.3",
        "E24-E29 (Mode 2): IPPE+HO is the best method in rotation (excluding GEOMREF) in all conditions.",
        "At every n of E24-E29, IPPE+HO's mean rotation error (best returned solution) is lower than RPP-SP's, EPnP's, RPnP's and HDZh+DLT's.",
        E24_29,
        "IPPE+HO",
        _others(L),
    )


def ippe_close_to_geomref_mode2(ctx, L):
    return every_claim(
        ctx,
        "C23",
        "4.5.3",
        "E24-E29: a very small gap between IPPE+HO and GEOMREF (virtually none at n = 4).",
        f"At every n of E24-E29, IPPE+HO's mean rotation error is at most {CLOSE:.2f}x GEOMREF's.",
        E24_29,
        "IPPE+HO",
        ["GEOMREF"],
        factor=CLOSE,
    )


def ippe_as_good_as_rpp_sp_translation_mode2(ctx, L):
    return every_claim(
        ctx,
        "C24",
        "4.5.3",
        "E24-E29: IPPE+HO performs as well as or better than RPP-SP in translation.",
        f"At every n of E24-E29, IPPE+HO's mean translation error is at most {AS_GOOD:.2f}x RPP-SP's.",
        E24_29,
        "IPPE+HO",
        [L["RPP-SP"]],
        metric="trans",
        factor=AS_GOOD,
    )


def hdzh_epnp_worse_mode2(ctx, L):
    stmt = "E24-E29: HDZh and EPnP perform rather worse than IPPE+HO, RPnP and RPP-SP."
    test = "At every n of E24-E29, the mean rotation errors of HDZh+DLT and of EPnP are each higher than those of IPPE+HO, RPnP and RPP-SP."
    good, bad = ["IPPE+HO", "RPnP", L["RPP-SP"]], ["HDZh+DLT", L["EPnP"]]
    why = ctx.missing(E24_29, good + bad)
    if why:
        return record("C25", "4.5.3", stmt, test, NOT_TESTED, why)
    c = Comparison()
    for g in good:
        c += compare_every(ctx, E24_29, g, bad)
    return record("C25", "4.5.3", stmt, test, c.status, c.evidence(with_z=False), c.fails)


CLAIMS = (
    ippe_best_in_rotation_medium_n,
    rpp_sp_mean_above_ippe,
    rpp_sp_median_approaches_ippe,
    ippe_close_to_geomref_beyond_15,
    rpnp_behind_in_translation,
    ippe_rpp_sp_translation_tie_under_model_noise,
    rpnp_is_next_best,
    others_gain_from_refinement,
    ippe_best_in_rotation_small_n,
    ippe_as_good_as_rpp_sp_translation_small_n,
    ippe_outperformed_at_4,
    ippe_much_worse_at_4_than_5,
    rpnp_gap_grows_with_model_noise,
    ippe_significantly_beats_rpnp_corners,
    ippe_beats_rpnp_translation_corners,
    ippe_beats_rpp_sp_rotation_corners,
    ippe_as_good_as_rpp_sp_translation_corners,
    rpp_sp_next_best_corners,
    ippe_best_in_rotation_mode2,
    ippe_close_to_geomref_mode2,
    ippe_as_good_as_rpp_sp_translation_mode2,
    hdzh_epnp_worse_mode2,
)
