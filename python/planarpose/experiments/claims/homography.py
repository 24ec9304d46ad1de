"""Claims of section 4.4: IPPE against the homography decompositions under five homography
estimators (E1-E5, Tables 3-7, Figure 1), and HO's speed."""

from __future__ import annotations

from ..experiments import HE_LABEL, HE_METHODS
from .common import (
    CLOSE,
    CONFIRMED,
    MEASURABLE,
    NOT_TESTED,
    PARTLY,
    UNMEASURABLE,
    Comparison,
    compare_every,
    fmt,
    ratio_claim,
    record,
    status_of,
)

E1_5 = ["E1", "E2", "E3", "E4", "E5"]
SECTION = "4.4"


def _lab(pose_method, he):
    return f"{pose_method}+{HE_LABEL[he]}"


PHD_LABELS = [_lab(p, h) for p in ("IPPE", "HDZh", "HDSt") for h in HE_METHODS]


def ippe_beats_phd_for_every_estimator(ctx, L):
    stmt = "IPPE consistently outperforms HDZh and HDSt for all HE methods (Tables 3-7)."
    test = (
        "For each of E1-E5 and each homography method h of DLT, TAUB, HO, MLGN, STGN: the mean rotation error "
        "and the mean translation error of IPPE+h, pooled over the sweep, are lower than those of HDZh+h and HDSt+h."
    )
    why = ctx.missing(E1_5, PHD_LABELS)
    if why:
        return record("C1", SECTION, stmt, test, NOT_TESTED, why)
    fails, checked, sig = [], 0, 0
    for e in E1_5:
        for h in HE_METHODS:
            for m in ("rot", "trans"):
                xi = ctx.pooled(e, _lab("IPPE", h), m)
                for o in ("HDZh", "HDSt"):
                    checked += 1
                    xo = ctx.pooled(e, _lab(o, h), m)
                    z = ctx.paired_z(e, _lab("IPPE", h), _lab(o, h), m)
                    sig += int(z is not None and z < -2)
                    if not xi < xo:
                        fails.append(f"{e} {m}: IPPE+{HE_LABEL[h]} {fmt(xi)} vs {o}+{HE_LABEL[h]} {fmt(xo)}")
    evidence = f"{checked - len(fails)} of {checked} comparisons hold ({sig} by more than 2 paired standard errors)"
    return record("C1", SECTION, stmt, test, status_of(checked, fails), evidence, fails)


def ippe_better_in_every_statistic(ctx, L):
    stmt = (
        "Figure 1: a clear improvement for IPPE in all error statistics across all experiments (HD methods with DLT)."
    )
    test = (
        "For each of E1-E5, every swept value, each IPPE+h (h of the five HE methods) and each statistic of "
        "mean/median rotation/translation error: IPPE+h is lower than HDZh+DLT and HDSt+DLT."
    )
    why = ctx.missing(E1_5, PHD_LABELS)
    if why:
        return record("C2", SECTION, stmt, test, NOT_TESTED, why)
    total = Comparison()
    for h in HE_METHODS:
        for m in ("rot", "trans"):
            for s in ("mean", "median"):
                c = compare_every(ctx, E1_5, _lab("IPPE", h), ["HDZh+DLT", "HDSt+DLT"], m, s)
                c.fails = [f"{m} {s}: {x}" for x in c.fails]
                total += c
    return record("C2", SECTION, stmt, test, total.status, total.evidence(with_z=False), total.fails)


def _paper_estimators(ctx, e):
    """The paper's four HE columns: MLGN where sigma_M = 0 (E1-E3), STGN in its place where
    model noise is swept (E4, E5)."""
    iterative = "stgn" if ctx.r[e]["sweep"] == "sigma_m" or ctx.r[e]["params"]["sigma_m"] > 0 else "mlgn"
    return ("dlt", "taubin", "ho", iterative)


def _estimator_ranking(ctx, cid, stmt, test, pose_methods, pick, want, measurable=False):
    test += (
        " The HE methods ranked are the paper's four per experiment: DLT, TAUB, HO and MLGN in E1-E3, "
        "STGN in place of MLGN in E4-E5 (model noise)."
    )
    if measurable:
        test += (
            f" Where {HE_LABEL[want]}'s pooled mean is within {MEASURABLE - 1:.0%} of the smallest, the data cannot "
            "rank it below the best: a tie, not a violation. If every experiment holds or ties, the status is "
            f"'{UNMEASURABLE}'; if some tie and some fail, partly confirmed."
        )
    why = ctx.missing(E1_5, PHD_LABELS)
    if why:
        return record(cid, SECTION, stmt, test, NOT_TESTED, why)
    fails, ev, checked, ties = [], [], 0, 0
    for e in E1_5:
        for p in pose_methods:
            vals = {h: ctx.pooled(e, _lab(p, h)) for h in _paper_estimators(ctx, e)}
            got = pick(vals)
            checked += 1
            gap = abs(vals[want] / vals[got] - 1)
            ev.append(
                f"{e} {p}: "
                + ", ".join(f"{HE_LABEL[h]} {fmt(v)}" for h, v in vals.items())
                + (f" ({HE_LABEL[want]} {gap:.2%} from {HE_LABEL[got]})" if got != want else "")
            )
            if got == want:
                continue
            if measurable and gap < MEASURABLE - 1:
                ties += 1
                continue
            z = ctx.paired_z(e, _lab(p, want), _lab(p, got), "rot")
            zs = f", paired z of {HE_LABEL[want]} - {HE_LABEL[got]} = {z:+.1f}" if z is not None else ""
            fails.append(f"{e} {p}: {HE_LABEL[got]} instead of {HE_LABEL[want]}, {gap:.2%} apart{zs}")
    status = status_of(checked, fails)
    head = f"{checked - len(fails) - ties} of {checked} hold"
    if measurable:
        head += f", {ties} tie (within {MEASURABLE - 1:.0%})"
        if ties and not fails:
            status = UNMEASURABLE
            head = "no measurable ranking: " + head
        elif ties:
            status = PARTLY
    return record(
        cid, SECTION, stmt, test, status, head + "; pooled mean rotation errors (deg): " + "; ".join(ev), fails
    )


def taub_is_worst(ctx, L):
    return _estimator_ranking(
        ctx,
        "C3",
        "TAUB consistently performs the worst for HDZh, HDSt and IPPE.",
        "For each of E1-E5 and each of IPPE, HDZh, HDSt: TAUB gives the highest pooled mean rotation error of the HE methods.",
        ("IPPE", "HDZh", "HDSt"),
        lambda v: max(v, key=v.get),
        "taubin",
        measurable=True,
    )


def dlt_is_best_for_phd(ctx, L):
    return _estimator_ranking(
        ctx,
        "C4",
        "Using the DLT gives the lowest errors for HDZh and HDSt.",
        "For each of E1-E5 and each of HDZh, HDSt: DLT gives the lowest pooled mean rotation error of the HE methods.",
        ("HDZh", "HDSt"),
        lambda v: min(v, key=v.get),
        "dlt",
        measurable=True,
    )


def ho_is_best_for_ippe(ctx, L):
    return _estimator_ranking(
        ctx,
        "C5",
        "The best performing HE method for IPPE is HO (very closely followed by DLT; about the same as ML).",
        "For each of E1-E5: HO gives IPPE's lowest pooled mean rotation error of the HE methods.",
        ("IPPE",),
        lambda v: min(v, key=v.get),
        "ho",
        measurable=True,
    )


def ippe_insensitive_to_estimator(ctx, L):
    stmt = "IPPE is rather insensitive to the choice of HE method."
    test = f"For each of E1-E5: the largest over the five HE methods of IPPE's pooled mean rotation error is at most {CLOSE:.2f}x the smallest."
    why = ctx.missing(E1_5, PHD_LABELS)
    if why:
        return record("C6", SECTION, stmt, test, NOT_TESTED, why)
    fails, ev = [], []
    for e in E1_5:
        vals = [ctx.pooled(e, _lab("IPPE", h)) for h in HE_METHODS]
        ratio = max(vals) / min(vals)
        ev.append(f"{e} {ratio:.3f}")
        if not ratio <= CLOSE:
            fails.append(f"{e}: max/min = {ratio:.3f}")
    return record("C6", SECTION, stmt, test, status_of(5, fails), "max/min ratios: " + ", ".join(ev), fails)


def ho_faster_than_dlt(ctx, L):
    stmt = "HO is also the fastest method; between 5-6 times faster to compute than the DLT [16]."
    test = (
        "On the Rust timing (this project's HO and DLT, homography alone, Table 12's configurations): at every n "
        "of the grid, DLT's median time over HO's exceeds 1 (direction) and is within a factor 2 of the paper's "
        "5.5x (magnitude); confirmed if both hold, partly if only the direction does. At n = 4 both use the "
        "closed-form four-point homography, so n = 4 is left out."
    )
    rust = (ctx.timing or {}).get("rust") or {}
    med = rust.get("median_ms", {})
    ho, dlt = "HO (homography)", "DLT (homography)"
    if ho not in med or dlt not in med:
        why = rust.get("unavailable_reason") or "the Rust timing of the homography estimators was not run"
        return record("C28", SECTION, stmt, test, NOT_TESTED, why)
    grid = [str(n) for n in rust["grid"] if n != 4 and str(n) in med[ho] and str(n) in med[dlt]]
    measured = {f"n={n}": med[dlt][n] / med[ho][n] for n in grid}
    out = ratio_claim("C28", SECTION, stmt, test, measured, dict.fromkeys(measured, 5.5))
    if out["status"] == PARTLY and all(r > 1 for r in measured.values()):
        out["evidence"] += " (HO faster everywhere, by less than the paper's factor)"
    elif out["status"] == CONFIRMED:
        out["evidence"] += " (HO faster everywhere, by about the paper's factor)"
    return out


CLAIMS = (
    ippe_beats_phd_for_every_estimator,
    ippe_better_in_every_statistic,
    taub_is_worst,
    dlt_is_best_for_phd,
    ho_is_best_for_ippe,
    ippe_insensitive_to_estimator,
    ho_faster_than_dlt,
)
