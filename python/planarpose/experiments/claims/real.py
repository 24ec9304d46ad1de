"""Claims of section 5 (real images), tested on one study (``experiments.real``): section 5.2
for chessboard / given-point studies, section 5.1 for template studies. Same thresholds and
variant reruns as the simulation claims."""

from __future__ import annotations

from .common import (
    AS_GOOD,
    CLOSE,
    NOT_TESTED,
    SIGNIF,
    ClaimContext,
    Comparison,
    compare_every,
    fmt,
    record,
    run_with_variants,
    status_of,
)

STUDY = "study"


def _ctx(result):
    return ClaimContext({STUDY: {**result, "name": STUDY}}, None)


def _sub_claim(ctx, L, cid, section, stmt, test, a, others, metric="rot", stat="mean", cond=None, factor=1.0):
    if not ctx.values(STUDY):
        return record(cid, section, stmt, test, NOT_TESTED, "no subsets")
    why = ctx.missing([STUDY], [a, *others])
    if why:
        return record(cid, section, stmt, test, NOT_TESTED, why)
    c = compare_every(ctx, [STUDY], a, others, metric, stat, cond, factor)
    return record(cid, section, stmt, test, c.status, c.evidence(stat == "mean"), c.fails)


# ---- section 5.2: sub-patterns --------------------------------------------------------------------


def ippe_rpp_sp_indistinguishable_from_geomref(ctx, L):
    stmt = "IPPE+HO and RPP-SP are virtually indistinguishable from GEOMREF (Figures 10, 11)."
    test = (
        f"At every sub-pattern size m, IPPE+HO's and RPP-SP's mean and median rotation errors are each at most "
        f"{CLOSE:.2f}x GEOMREF's."
    )
    c = Comparison()
    if not ctx.values(STUDY):
        return record("R1", "5.2", stmt, test, NOT_TESTED, "no subsets")
    for stat in ("mean", "median"):
        for a in ("IPPE+HO", L["RPP-SP"]):
            c += compare_every(ctx, [STUDY], a, ["GEOMREF"], "rot", stat, factor=CLOSE)
    ratios = {
        a: [ctx.stat(STUDY, a, vi) / ctx.stat(STUDY, "GEOMREF", vi) for vi in range(len(ctx.values(STUDY)))]
        for a in ("IPPE+HO", L["RPP-SP"])
    }
    ev = (
        c.evidence(False)
        + "; mean rotation error over GEOMREF's: "
        + ", ".join(f"{a} {min(r):.3f}-{max(r):.3f}" for a, r in ratios.items())
    )
    return record("R1", "5.2", stmt, test, c.status, ev, c.fails)


def hdzh_epnp_significantly_worse(ctx, L):
    stmt = "HDZh and EPnP perform significantly worse (than IPPE+HO and RPP-SP; Figures 10, 11)."
    test = f"At every m, HDZh+DLT's and EPnP's mean rotation errors are each at least {SIGNIF}x IPPE+HO's and RPP-SP's."
    if not ctx.values(STUDY):
        return record("R2", "5.2", stmt, test, NOT_TESTED, "no subsets")
    c = Comparison()
    for good in ("IPPE+HO", L["RPP-SP"]):
        c += compare_every(ctx, [STUDY], good, ["HDZh+DLT", L["EPnP"]], "rot", factor=1 / SIGNIF)
    return record("R2", "5.2", stmt, test, c.status, c.evidence(False), c.fails)


# ---- section 5.1: windows -------------------------------------------------------------------------


def ippe_most_accurate_rpp_sp_second(ctx, L, result):
    stmt = "Table 11 (all correspondences): IPPE+HO is the most accurate method with RPP-SP following in second."
    test = (
        "Over the images, mean rotation error on all correspondences against the gold standard: IPPE+HO lowest "
        "of the non-GEOMREF methods (RPP-SP, EPnP, RPnP, HDZh+DLT), RPP-SP second."
    )
    allp = result["all_points"]
    names = ["IPPE+HO", L["RPP-SP"], L["EPnP"], "RPnP", "HDZh+DLT"]
    if any(allp.get(m, {}).get("rot", {}).get("count", 0) == 0 for m in names):
        return record("R3", "5.1", stmt, test, NOT_TESTED, "a method has no result on all correspondences")
    means = {m: allp[m]["rot"]["mean"] for m in names}
    order = sorted(means, key=means.get)
    fails = []
    if order[0] != "IPPE+HO":
        fails.append(f"most accurate: {order[0]}")
    if order[1] != L["RPP-SP"]:
        fails.append(f"second: {order[1]}")
    ev = "mean rotation error (deg): " + ", ".join(f"{m} {fmt(means[m])}" for m in order)
    return record("R3", "5.1", stmt, test, status_of(2, fails), ev, fails)


def ippe_marginally_worse_than_rpp_sp_smallest_window(ctx, L):
    r0 = ctx.values(STUDY)[0] if ctx.values(STUDY) else None
    return _sub_claim(
        ctx,
        L,
        "R4",
        "5.1",
        "IPPE+HO performs marginally worse than RPP-SP for the smallest window (r = 5.22 mm).",
        "At the smallest radius, RPP-SP's mean rotation error is lower than IPPE+HO's.",
        L["RPP-SP"],
        ["IPPE+HO"],
        cond=lambda v: v == r0,
    )


def ippe_close_to_geomref_beyond_second_window(ctx, L):
    vals = ctx.values(STUDY)
    r1 = vals[1] if len(vals) > 1 else float("inf")
    return _sub_claim(
        ctx,
        L,
        "R5",
        "5.1",
        "Beyond r = 10.4 mm IPPE+HO consistently performs very close to GEOMREF (Figure 8).",
        f"At every radius beyond the second (10.4 mm of the paper's 120 mm), IPPE+HO's mean rotation error is at "
        f"most {CLOSE:.2f}x GEOMREF's.",
        "IPPE+HO",
        ["GEOMREF"],
        cond=lambda v: v > r1,
        factor=CLOSE,
    )


def ippe_as_good_as_rpp_sp_beyond_second_window(ctx, L):
    vals = ctx.values(STUDY)
    r1 = vals[1] if len(vals) > 1 else float("inf")
    return _sub_claim(
        ctx,
        L,
        "R6",
        "5.1",
        "Beyond r = 10.4 mm IPPE+HO consistently performs as well as or better than the next-best method (RPP-SP).",
        f"At every radius beyond the second, IPPE+HO's mean rotation error is at most {AS_GOOD:.2f}x RPP-SP's.",
        "IPPE+HO",
        [L["RPP-SP"]],
        cond=lambda v: v > r1,
        factor=AS_GOOD,
    )


def nearly_always_right_beyond_fourth_window(ctx, L):
    stmt = (
        "Beyond r = 20.9 mm IPPE+HO and GEOMREF find the correct solution nearly all the time; 99.6% of samples "
        "have a rotation error below 10 degrees."
    )
    test = "At every radius beyond the fourth (20.9 mm of the paper's 120 mm), at least 99% of IPPE+HO's and GEOMREF's windows have a rotation error below 10°."
    vals = ctx.values(STUDY)
    if len(vals) < 5:
        return record("R7", "5.1", stmt, test, NOT_TESTED, "fewer than five radii")
    fails, ev, k = [], [], 0
    for vi, v in enumerate(vals):
        if vi < 4:
            continue
        for m in ("IPPE+HO", "GEOMREF"):
            share = ctx.r[STUDY]["per_value"][vi]["stats"][m]["rot_below_10deg"]
            k += 1
            ev.append(f"r={v:.3g} {m} {share:.1%}")
            if not share >= 0.99:
                fails.append(f"r={v:.3g}: {m} {share:.1%}")
    return record("R7", "5.1", stmt, test, status_of(k, fails), "below 10°: " + ", ".join(ev), fails)


def evaluate_real(result) -> list:
    """The claims of the study's section, each rerun with this project's variants where it names
    RPP-SP or EPnP."""
    if result["kind"] == "template":
        fns = [
            lambda c, L: ippe_most_accurate_rpp_sp_second(c, L, result),
            ippe_marginally_worse_than_rpp_sp_smallest_window,
            ippe_close_to_geomref_beyond_second_window,
            ippe_as_good_as_rpp_sp_beyond_second_window,
            nearly_always_right_beyond_fourth_window,
        ]
    else:
        fns = [ippe_rpp_sp_indistinguishable_from_geomref, hdzh_epnp_significantly_worse]
    return run_with_variants(fns, _ctx(result))
