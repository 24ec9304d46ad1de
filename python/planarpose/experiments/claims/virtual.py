"""Claims of section 4.6: IPPE+HO against P3P on virtual correspondences (E6-E8, E18-E20,
Figure 6)."""

from __future__ import annotations

from .common import CONFIRMED, NOT_CONFIRMED, NOT_TESTED, PARTLY, Comparison, compare_every, record, status_of

EXPERIMENTS = ["E6", "E7", "E8", "E18", "E19", "E20"]
P3P = ["P3P-Random", "P3P-Regular", "RPnP-Virtual"]
SECTION = "4.6"


def ippe_beats_virtual_p3p(ctx, L):
    stmt = "IPPE+HO consistently performs better than P3P-Random, P3P-Regular and RPnP-Virtual (Figure 6)."
    test = "At every n of E6-E8 and E18-E20, IPPE+HO's mean rotation error and mean translation error are lower than each of the three."
    why = ctx.missing(EXPERIMENTS, ["IPPE+HO", *P3P])
    if why:
        return record("C26", SECTION, stmt, test, NOT_TESTED, why)
    c = Comparison()
    for metric in ("rot", "trans"):
        c += compare_every(ctx, EXPERIMENTS, "IPPE+HO", P3P, metric)
    return record("C26", SECTION, stmt, test, c.status, c.evidence(with_z=False), c.fails)


def p3p_random_fails_3_to_4_percent(ctx, L):
    stmt = "P3P-Random returns zero solutions 3-4% of the time depending on noise."
    test = (
        "P3P-Random's share of trials without a solution, per experiment of E6-E8 and E18-E20, lies in [3%, 4%]. "
        "planarpose's P3P-Random redraws virtual triangles smaller than 1 % of the bounding box (see the notes "
        "for the measured effect of that filter)."
    )
    why = ctx.missing(EXPERIMENTS, ["P3P-Random"])
    if why:
        return record("C27", SECTION, stmt, test, NOT_TESTED, why)
    fails, ev = [], []
    for e in EXPERIMENTS:
        p = ctx.r[e]["pooled"]["P3P-Random"]["rot"]
        rate = p["failures"] / max(1, p["failures"] + p["count"])
        ev.append(f"{e} {rate:.2%}")
        if not 0.03 <= rate <= 0.04:
            fails.append(f"{e}: {rate:.2%}")
    return record("C27", SECTION, stmt, test, status_of(len(EXPERIMENTS), fails), "rates: " + ", ".join(ev), fails)


def p3p_regular_returns_one_or_two(ctx, L):
    stmt = "Because the points of P3P-Regular are at right angles, it returns at least one solution, and at most two."
    test = (
        "Over every trial of E6-E8 and E18-E20, P3P-Regular returns 1 or 2 candidates (a call that fails counts "
        "as 0). Confirmed if every trial does; the histogram of candidate counts is reported."
    )
    why = ctx.missing(EXPERIMENTS, ["P3P-Regular"])
    if why:
        return record("C32", SECTION, stmt, test, NOT_TESTED, why)
    total = None
    for e in EXPERIMENTS:
        for vi in range(len(ctx.values(e))):
            h = ctx.solutions(e, "P3P-Regular", vi)
            if h is None:
                return record("C32", SECTION, stmt, test, NOT_TESTED, "candidate counts were not recorded")
            total = list(h) if total is None else [a + b for a, b in zip(total, h)]
    trials = sum(total)
    ok = total[1] + total[2]
    fails = [f"{k} candidates in {c} trials" for k, c in enumerate(total) if c and k not in (1, 2)]
    evidence = f"{ok} of {trials} trials return 1 or 2; histogram " + ", ".join(
        f"{k}: {c}" for k, c in enumerate(total) if c
    )
    status = CONFIRMED if not fails else (NOT_CONFIRMED if ok == 0 else PARTLY)
    return record("C32", SECTION, stmt, test, status, evidence, fails)


CLAIMS = (ippe_beats_virtual_p3p, p3p_random_fails_3_to_4_percent, p3p_regular_returns_one_or_two)
