"""The claims of sections 4 and 5.3.1, each with a precise test evaluated on this run's numbers.

Thresholds are fixed here, once, before looking at any result, and stated in the report:
"close to" means within CLOSE (10 %), "as well as or better" means at most AS_GOOD (5 %) worse,
"significantly worse" means at least SIGNIF times (1.5x) the error, "by far" at least BY_FAR
times (3x). Statuses are decided on point estimates (means or medians over the trials of one swept
value, or pooled over the sweep where stated); paired z-scores of mean differences are reported
beside them so that a violation within sampling noise can be told from a real one.
"""

from __future__ import annotations

import math

from .experiments import HE_LABEL, HE_METHODS

CLOSE = 1.10
AS_GOOD = 1.05
SIGNIF = 1.5
BY_FAR = 3.0

CONFIRMED, PARTLY, NOT_CONFIRMED, NOT_TESTED = "confirmed", "partly confirmed", "not confirmed", "not tested"
NONITER = ("IPPE+HO", "RPP-SP", "EPnP", "RPnP", "HDZh+DLT")


def _fmt(x):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    if abs(x) >= 100:
        return f"{x:.0f}"
    if abs(x) >= 10:
        return f"{x:.1f}"
    if abs(x) >= 0.01:
        return f"{x:.3f}"
    return f"{x:.2e}"


class _Ctx:
    def __init__(self, results, timing):
        self.r = results or {}
        self.timing = timing
        self.sig_holds = 0  # holding mean comparisons with paired z < -2
        self.noise_fails = 0  # violated mean comparisons with paired |z| < 2

    def missing(self, exps, labels):
        """Why a claim cannot be tested, or None."""
        for e in exps:
            if e not in self.r:
                return f"experiment {e} was not run"
            for lab in labels:
                if lab not in self.r[e]["methods"]:
                    name = {u["label"]: u["method"] for u in self.r[e].get("unavailable", [])}.get(lab, lab)
                    return f"method {name} ({lab}) not available in this build"
        return None

    def stat(self, e, lab, vi, metric="rot", stat="mean"):
        return self.r[e]["per_value"][vi]["stats"][lab][metric][stat]

    def pooled(self, e, lab, metric="rot", stat="mean"):
        return self.r[e]["pooled"][lab][metric][stat]

    def values(self, e):
        return self.r[e]["values"]


def _claim(cid, section, statement, test, status, evidence, fails=None):
    return {
        "id": cid,
        "section": section,
        "claim": statement,
        "test": test,
        "status": status,
        "evidence": evidence,
        "violations": (fails or [])[:12],
        "n_violations": len(fails or []),
    }


def _z(paired, a, b, metric):
    """(mean of err(a) - err(b)) / its standard error on the same trials, or None."""
    if not paired:
        return None
    if f"{a}|{b}" in paired:
        m, se, _ = paired[f"{a}|{b}"][metric]
    elif f"{b}|{a}" in paired:
        m, se, _ = paired[f"{b}|{a}"][metric]
        m = -m
    else:
        return None
    if m is None or se is None or not (math.isfinite(m) and math.isfinite(se)) or se == 0:
        return None
    return m / se


def _compare_every(ctx, exps, a, others, metric="rot", stat="mean", cond=None, factor=1.0):
    """Check stat(a) < factor * stat(b) for every b in others, every value (cond filters values).
    Returns (checked, violations list of strings). For means, each violation is annotated with
    the paired z-score of the difference (|z| < 2: within sampling noise), and ctx.sig counts
    the holding comparisons whose paired difference is beyond 2 standard errors."""
    checked, fails = 0, []
    for e in exps:
        for vi, v in enumerate(ctx.values(e)):
            if cond is not None and not cond(v):
                continue
            xa = ctx.stat(e, a, vi, metric, stat)
            for b in others:
                xb = ctx.stat(e, b, vi, metric, stat)
                checked += 1
                ok = factor * xb > xa if factor == 1.0 else xa <= factor * xb
                z = _z(ctx.r[e]["per_value"][vi].get("paired"), a, b, metric) if stat == "mean" else None
                if not (math.isfinite(xa) and math.isfinite(xb) and ok):
                    zs = f" (paired z = {z:+.1f})" if z is not None else ""
                    fails.append(f"{e} {ctx.r[e]['sweep']}={v}: {a} {_fmt(xa)} vs {b} {_fmt(xb)}{zs}")
                    if z is not None and abs(z) < 2:
                        ctx.noise_fails += 1
                elif z is not None and z < -2:
                    ctx.sig_holds += 1
    return checked, fails


def _status_all(checked, fails):
    return CONFIRMED if not fails else (NOT_CONFIRMED if len(fails) == checked else PARTLY)


def _every_claim(ctx, cid, section, statement, test, exps, a, others, metric="rot", stat="mean", cond=None, factor=1.0):
    why = ctx.missing(exps, [a, *others])
    if why:
        return _claim(cid, section, statement, test, NOT_TESTED, why)
    ctx.sig_holds = ctx.noise_fails = 0
    checked, fails = _compare_every(ctx, exps, a, others, metric, stat, cond, factor)
    ev = f"{checked - len(fails)} of {checked} comparisons hold"
    if stat == "mean":
        ev += f" ({ctx.sig_holds} of the holding ones by more than 2 paired standard errors"
        ev += f"; {ctx.noise_fails} of the {len(fails)} violations within 2 standard errors)" if fails else ")"
    return _claim(cid, section, statement, test, _status_all(checked, fails), ev, fails)


def evaluate(results: dict, timing: dict | None) -> list:
    c = _Ctx(results, timing)
    out = []
    e15 = ["E1", "E2", "E3", "E4", "E5"]

    def lab(pm, he):
        return f"{pm}+{HE_LABEL[he]}"

    # ---- section 4.4 -----------------------------------------------------------------------------
    stmt = "IPPE consistently outperforms HDZh and HDSt for all HE methods (Tables 3-7)."
    test = (
        "For each of E1-E5 and each homography method h of DLT, TAUB, HO, MLGN, STGN: the mean rotation error "
        "and the mean translation error of IPPE+h, pooled over the sweep, are lower than those of HDZh+h and HDSt+h."
    )
    labels = [lab(p, h) for p in ("IPPE", "HDZh", "HDSt") for h in HE_METHODS]
    why = c.missing(e15, labels)
    if why:
        out.append(_claim("C1", "4.4", stmt, test, NOT_TESTED, why))
    else:
        fails, checked = [], 0
        sig = 0
        for e in e15:
            for h in HE_METHODS:
                for m in ("rot", "trans"):
                    xi = c.pooled(e, lab("IPPE", h), m)
                    for o in ("HDZh", "HDSt"):
                        checked += 1
                        xo = c.pooled(e, lab(o, h), m)
                        z = _z(c.r[e].get("pooled_paired"), lab("IPPE", h), lab(o, h), m)
                        sig += int(z is not None and z < -2)
                        if not xi < xo:
                            fails.append(f"{e} {m}: IPPE+{HE_LABEL[h]} {_fmt(xi)} vs {o}+{HE_LABEL[h]} {_fmt(xo)}")
        out.append(
            _claim(
                "C1",
                "4.4",
                stmt,
                test,
                _status_all(checked, fails),
                f"{checked - len(fails)} of {checked} comparisons hold ({sig} by more than 2 paired standard errors)",
                fails,
            )
        )

    stmt = (
        "Figure 1: a clear improvement for IPPE in all error statistics across all experiments (HD methods with DLT)."
    )
    test = (
        "For each of E1-E5, every swept value, each IPPE+h (h of the five HE methods) and each statistic of "
        "mean/median rotation/translation error: IPPE+h is lower than HDZh+DLT and HDSt+DLT."
    )
    why = c.missing(e15, labels)
    if why:
        out.append(_claim("C2", "4.4", stmt, test, NOT_TESTED, why))
    else:
        checked, fails = 0, []
        for h in HE_METHODS:
            for m in ("rot", "trans"):
                for s in ("mean", "median"):
                    k, f = _compare_every(c, e15, lab("IPPE", h), ["HDZh+DLT", "HDSt+DLT"], m, s)
                    checked += k
                    fails += [f"{m} {s}: {x}" for x in f]
        out.append(
            _claim(
                "C2",
                "4.4",
                stmt,
                test,
                _status_all(checked, fails),
                f"{checked - len(fails)} of {checked} comparisons hold",
                fails,
            )
        )

    def he_set(e):
        """The paper's four HE columns: MLGN where sigma_M = 0 (E1-E3), STGN in its place where
        model noise is swept (E4, E5)."""
        it = "stgn" if c.r[e]["sweep"] == "sigma_m" or c.r[e]["params"]["sigma_m"] > 0 else "mlgn"
        return ("dlt", "taubin", "ho", it)

    def he_rank_claim(cid, stmt, test, pose_methods, pick, want):
        test += (
            " The HE methods ranked are the paper's four per experiment: DLT, TAUB, HO and MLGN in E1-E3, "
            "STGN in place of MLGN in E4-E5 (model noise)."
        )
        why = c.missing(e15, labels)
        if why:
            return _claim(cid, "4.4", stmt, test, NOT_TESTED, why)
        fails, ev, checked = [], [], 0
        for e in e15:
            for p in pose_methods:
                vals = {h: c.pooled(e, lab(p, h)) for h in he_set(e)}
                got = pick(vals)
                checked += 1
                ev.append(f"{e} {p}: " + ", ".join(f"{HE_LABEL[h]} {_fmt(v)}" for h, v in vals.items()))
                if got != want:
                    z = _z(c.r[e].get("pooled_paired"), lab(p, want), lab(p, got), "rot")
                    zs = f", paired z of {HE_LABEL[want]} - {HE_LABEL[got]} = {z:+.1f}" if z is not None else ""
                    fails.append(f"{e} {p}: {HE_LABEL[got]} instead of {HE_LABEL[want]}{zs}")
        return _claim(
            cid,
            "4.4",
            stmt,
            test,
            _status_all(checked, fails),
            f"{checked - len(fails)} of {checked} hold; pooled mean rotation errors (deg): " + "; ".join(ev),
            fails,
        )

    out.append(
        he_rank_claim(
            "C3",
            "TAUB consistently performs the worst for HDZh, HDSt and IPPE.",
            "For each of E1-E5 and each of IPPE, HDZh, HDSt: TAUB gives the highest pooled mean rotation error of the HE methods.",
            ("IPPE", "HDZh", "HDSt"),
            lambda v: max(v, key=v.get),
            "taubin",
        )
    )
    out.append(
        he_rank_claim(
            "C4",
            "Using the DLT gives the lowest errors for HDZh and HDSt.",
            "For each of E1-E5 and each of HDZh, HDSt: DLT gives the lowest pooled mean rotation error of the HE methods.",
            ("HDZh", "HDSt"),
            lambda v: min(v, key=v.get),
            "dlt",
        )
    )
    out.append(
        he_rank_claim(
            "C5",
            "The best performing HE method for IPPE is HO (very closely followed by DLT; about the same as ML).",
            "For each of E1-E5: HO gives IPPE's lowest pooled mean rotation error of the HE methods.",
            ("IPPE",),
            lambda v: min(v, key=v.get),
            "ho",
        )
    )

    stmt = "IPPE is rather insensitive to the choice of HE method."
    test = f"For each of E1-E5: the largest over the five HE methods of IPPE's pooled mean rotation error is at most {CLOSE:.2f}x the smallest."
    why = c.missing(e15, labels)
    if why:
        out.append(_claim("C6", "4.4", stmt, test, NOT_TESTED, why))
    else:
        fails, ev = [], []
        for e in e15:
            vals = [c.pooled(e, lab("IPPE", h)) for h in HE_METHODS]
            ratio = max(vals) / min(vals)
            ev.append(f"{e} {ratio:.3f}")
            if not ratio <= CLOSE:
                fails.append(f"{e}: max/min = {ratio:.3f}")
        out.append(_claim("C6", "4.4", stmt, test, _status_all(5, fails), "max/min ratios: " + ", ".join(ev), fails))

    # ---- section 4.5.1: E6-E11, n = 8 -> 50 --------------------------------------------------------
    e611 = [f"E{k}" for k in range(6, 12)]
    others = [m for m in NONITER if m != "IPPE+HO"]
    out.append(
        _every_claim(
            c,
            "C7",
            "4.5.1",
            "E6-E11: across all conditions IPPE+HO is the best method in rotation (excluding GEOMREF).",
            "At every n of E6-E11, IPPE+HO's mean rotation error is lower than that of RPP-SP, EPnP, RPnP and HDZh+DLT.",
            e611,
            "IPPE+HO",
            others,
        )
    )
    out.append(
        _every_claim(
            c,
            "C8",
            "4.5.1",
            "E6-E11: RPP-SP's mean rotation error remains larger than IPPE+HO's.",
            "At every n of E6-E11, IPPE+HO's mean rotation error is lower than RPP-SP's.",
            e611,
            "IPPE+HO",
            ["RPP-SP"],
        )
    )
    out.append(
        _every_claim(
            c,
            "C9",
            "4.5.1",
            "E6-E11: in median rotation error RPP-SP approaches but never exceeds IPPE+HO.",
            "At every n of E6-E11, IPPE+HO's median rotation error is at most RPP-SP's (we read 'exceeds' as 'does better').",
            e611,
            "IPPE+HO",
            ["RPP-SP"],
            stat="median",
            factor=1.0 + 1e-12,
        )
    )
    stmt = "E6-E11: beyond n = 15 the performance of IPPE+HO is very close to GEOMREF (gains of refinement very small)."
    test = (
        f"At every n > 15 of E6-E11, IPPE+HO's mean rotation error and mean translation error are at most {CLOSE:.2f}x "
        "GEOMREF's."
    )
    why = c.missing(e611, ["IPPE+HO", "GEOMREF"])
    if why:
        out.append(_claim("C10", "4.5.1", stmt, test, NOT_TESTED, why))
    else:
        k1, f1 = _compare_every(c, e611, "IPPE+HO", ["GEOMREF"], "rot", cond=lambda v: v > 15, factor=CLOSE)
        k2, f2 = _compare_every(c, e611, "IPPE+HO", ["GEOMREF"], "trans", cond=lambda v: v > 15, factor=CLOSE)
        ratios = []
        for e in e611:
            for vi, v in enumerate(c.values(e)):
                if v > 15:
                    ratios.append(c.stat(e, "IPPE+HO", vi) / c.stat(e, "GEOMREF", vi))
        out.append(
            _claim(
                "C10",
                "4.5.1",
                stmt,
                test,
                _status_all(k1 + k2, f1 + f2),
                f"{k1 + k2 - len(f1 + f2)} of {k1 + k2} comparisons hold; IPPE+HO/GEOMREF mean rotation "
                f"error ratio for n > 15 ranges {min(ratios):.3f}-{max(ratios):.3f}",
                f1 + f2,
            )
        )
    out.append(
        _every_claim(
            c,
            "C11",
            "4.5.1",
            "E6-E11: RPnP performs behind IPPE+HO and RPP-SP in translation for all experiments.",
            "At every n of E6-E11, RPnP's mean translation error is higher than IPPE+HO's and RPP-SP's "
            "(tested as: both IPPE+HO and RPP-SP lower than RPnP).",
            e611,
            "IPPE+HO",
            ["RPnP"],
            metric="trans",
        )
    )
    if not c.missing(e611, ["RPP-SP", "RPnP"]):
        k, f = _compare_every(c, e611, "RPP-SP", ["RPnP"], "trans")
        out[-1]["violations"] += f
        out[-1]["n_violations"] += len(f)
        kk = int(out[-1]["evidence"].split(" of ")[1].split()[0]) + k
        nf = out[-1]["n_violations"]
        out[-1]["evidence"] = f"{kk - nf} of {kk} comparisons hold"
        out[-1]["status"] = CONFIRMED if nf == 0 else (NOT_CONFIRMED if nf == kk else PARTLY)
    stmt = "E9-E11: negligible difference between IPPE+HO and RPP-SP in translation when model noise increases."
    test = f"At every n of E9-E11, IPPE+HO's and RPP-SP's mean translation errors differ by at most {CLOSE - 1:.0%} (ratio in [1/{CLOSE:.2f}, {CLOSE:.2f}])."
    e911 = ["E9", "E10", "E11"]
    why = c.missing(e911, ["IPPE+HO", "RPP-SP"])
    if why:
        out.append(_claim("C12", "4.5.1", stmt, test, NOT_TESTED, why))
    else:
        fails, rs, k = [], [], 0
        for e in e911:
            for vi, v in enumerate(c.values(e)):
                r = c.stat(e, "IPPE+HO", vi, "trans") / c.stat(e, "RPP-SP", vi, "trans")
                rs.append(r)
                k += 1
                if not (1 / CLOSE <= r <= CLOSE):
                    fails.append(f"{e} n={v}: ratio {r:.3f}")
        out.append(
            _claim(
                "C12",
                "4.5.1",
                stmt,
                test,
                _status_all(k, fails),
                f"{k - len(fails)} of {k} hold; ratios {min(rs):.3f}-{max(rs):.3f}",
                fails,
            )
        )

    # ---- section 4.5.2: E12-E17, n = 4 -> 10 -------------------------------------------------------
    e1217 = [f"E{k}" for k in range(12, 18)]
    out.append(
        _every_claim(
            c,
            "C13",
            "4.5.2",
            "E12-E17: for n >= 6 IPPE+HO is the best method in rotation across all conditions (excluding GEOMREF).",
            "At every n >= 6 of E12-E17, IPPE+HO's mean rotation error is lower than RPP-SP's, EPnP's, RPnP's and HDZh+DLT's.",
            e1217,
            "IPPE+HO",
            others,
            cond=lambda v: v >= 6,
        )
    )
    out.append(
        _every_claim(
            c,
            "C14",
            "4.5.2",
            "E12-E17: for n >= 6 IPPE+HO performs as well as or better than RPP-SP in translation.",
            f"At every n >= 6 of E12-E17, IPPE+HO's mean translation error is at most {AS_GOOD:.2f}x RPP-SP's.",
            e1217,
            "IPPE+HO",
            ["RPP-SP"],
            metric="trans",
            cond=lambda v: v >= 6,
            factor=AS_GOOD,
        )
    )
    stmt = "E12-E17 (random points): for n = 4 IPPE+HO is outperformed by RPnP and RPP-SP."
    test = "At n = 4 in each of E12-E17, RPnP's and RPP-SP's mean rotation errors are both lower than IPPE+HO's."
    why = c.missing(e1217, ["IPPE+HO", "RPnP", "RPP-SP"])
    if why:
        out.append(_claim("C15", "4.5.2", stmt, test, NOT_TESTED, why))
    else:
        fails, ev, k = [], [], 0
        for e in e1217:
            vi = c.values(e).index(4)
            xi = c.stat(e, "IPPE+HO", vi)
            for o in ("RPnP", "RPP-SP"):
                k += 1
                xo = c.stat(e, o, vi)
                if not xo < xi:
                    fails.append(f"{e}: {o} {_fmt(xo)} vs IPPE+HO {_fmt(xi)}")
            ev.append(
                f"{e} IPPE+HO {_fmt(xi)}, RPnP {_fmt(c.stat(e, 'RPnP', vi))}, RPP-SP {_fmt(c.stat(e, 'RPP-SP', vi))}"
            )
        out.append(
            _claim(
                "C15",
                "4.5.2",
                stmt,
                test,
                _status_all(k, fails),
                "mean rotation error at n = 4 (deg): " + "; ".join(ev),
                fails,
            )
        )
    stmt = "E12-E17: the performance of IPPE+HO is significantly worse at n = 4 than at n = 5."
    test = f"In each of E12-E17, IPPE+HO's mean rotation error at n = 4 is at least {SIGNIF}x that at n = 5."
    why = c.missing(e1217, ["IPPE+HO"])
    if why:
        out.append(_claim("C16", "4.5.2", stmt, test, NOT_TESTED, why))
    else:
        fails, ev = [], []
        for e in e1217:
            v = c.values(e)
            r = c.stat(e, "IPPE+HO", v.index(4)) / c.stat(e, "IPPE+HO", v.index(5))
            ev.append(f"{e} {r:.2f}x")
            if not r >= SIGNIF:
                fails.append(f"{e}: {r:.2f}x")
        out.append(
            _claim("C16", "4.5.2", stmt, test, _status_all(6, fails), "ratios n=4 / n=5: " + ", ".join(ev), fails)
        )
    stmt = "E15-E17: at n = 4 the gap between RPnP and GEOMREF is larger for larger sigma_M."
    test = "RPnP's mean rotation error over GEOMREF's at n = 4 increases strictly from E15 (sigma_M 0.5) to E16 (3) to E17 (8)."
    why = c.missing(["E15", "E16", "E17"], ["RPnP", "GEOMREF"])
    if why:
        out.append(_claim("C17", "4.5.2", stmt, test, NOT_TESTED, why))
    else:
        rs = [
            c.stat(e, "RPnP", c.values(e).index(4)) / c.stat(e, "GEOMREF", c.values(e).index(4))
            for e in ("E15", "E16", "E17")
        ]
        ok = rs[0] < rs[1] < rs[2]
        out.append(
            _claim(
                "C17",
                "4.5.2",
                stmt,
                test,
                CONFIRMED if ok else NOT_CONFIRMED,
                "ratios E15, E16, E17: " + ", ".join(f"{r:.3f}" for r in rs),
                [] if ok else ["not strictly increasing"],
            )
        )

    # ---- section 4.5.2: E18-E23, corners -------------------------------------------------------------
    e1823 = [f"E{k}" for k in range(18, 24)]
    out.append(
        _every_claim(
            c,
            "C18",
            "4.5.2",
            "E18-E23 (corners): IPPE+HO significantly outperforms RPnP in rotation and translation for all n.",
            "At every n of E18-E23, IPPE+HO's mean rotation error is lower than RPnP's (the translation half is C19).",
            e1823,
            "IPPE+HO",
            ["RPnP"],
        )
    )
    out.append(
        _every_claim(
            c,
            "C19",
            "4.5.2",
            "E18-E23 (corners): IPPE+HO outperforms RPnP in translation for all n.",
            "At every n of E18-E23, IPPE+HO's mean translation error is lower than RPnP's.",
            e1823,
            "IPPE+HO",
            ["RPnP"],
            metric="trans",
        )
    )
    out.append(
        _every_claim(
            c,
            "C20",
            "4.5.2",
            "E18-E23: with respect to rotation, RPP-SP is consistently outperformed by IPPE+HO.",
            "At every n of E18-E23, IPPE+HO's mean rotation error is lower than RPP-SP's.",
            e1823,
            "IPPE+HO",
            ["RPP-SP"],
        )
    )
    out.append(
        _every_claim(
            c,
            "C21",
            "4.5.2",
            "E18-E23: in translation IPPE+HO performs at least as well as RPP-SP.",
            f"At every n of E18-E23, IPPE+HO's mean translation error is at most {AS_GOOD:.2f}x RPP-SP's.",
            e1823,
            "IPPE+HO",
            ["RPP-SP"],
            metric="trans",
            factor=AS_GOOD,
        )
    )

    # ---- section 4.5.3: E24-E29, Mode 2 ---------------------------------------------------------------
    e2429 = [f"E{k}" for k in range(24, 30)]
    out.append(
        _every_claim(
            c,
            "C22",
            "4.5.3",
            "E24-E29 (Mode 2): IPPE+HO is the best method in rotation (excluding GEOMREF) in all conditions.",
            "At every n of E24-E29, IPPE+HO's mean rotation error (best returned solution) is lower than RPP-SP's, EPnP's, RPnP's and HDZh+DLT's.",
            e2429,
            "IPPE+HO",
            others,
        )
    )
    out.append(
        _every_claim(
            c,
            "C23",
            "4.5.3",
            "E24-E29: a very small gap between IPPE+HO and GEOMREF (virtually none at n = 4).",
            f"At every n of E24-E29, IPPE+HO's mean rotation error is at most {CLOSE:.2f}x GEOMREF's.",
            e2429,
            "IPPE+HO",
            ["GEOMREF"],
            factor=CLOSE,
        )
    )
    out.append(
        _every_claim(
            c,
            "C24",
            "4.5.3",
            "E24-E29: IPPE+HO performs as well as or better than RPP-SP in translation.",
            f"At every n of E24-E29, IPPE+HO's mean translation error is at most {AS_GOOD:.2f}x RPP-SP's.",
            e2429,
            "IPPE+HO",
            ["RPP-SP"],
            metric="trans",
            factor=AS_GOOD,
        )
    )
    stmt = "E24-E29: HDZh and EPnP perform rather worse than IPPE+HO, RPnP and RPP-SP."
    test = "At every n of E24-E29, the mean rotation errors of HDZh+DLT and of EPnP are each higher than those of IPPE+HO, RPnP and RPP-SP."
    why = c.missing(e2429, ["HDZh+DLT", "EPnP", "IPPE+HO", "RPnP", "RPP-SP"])
    if why:
        out.append(_claim("C25", "4.5.3", stmt, test, NOT_TESTED, why))
    else:
        k, fails = 0, []
        for good in ("IPPE+HO", "RPnP", "RPP-SP"):
            kk, ff = _compare_every(c, e2429, good, ["HDZh+DLT", "EPnP"])
            k += kk
            fails += ff
        out.append(
            _claim(
                "C25", "4.5.3", stmt, test, _status_all(k, fails), f"{k - len(fails)} of {k} comparisons hold", fails
            )
        )

    # ---- section 4.6 -----------------------------------------------------------------------------------
    ep3 = ["E6", "E7", "E8", "E18", "E19", "E20"]
    p3p = ["P3P-Random", "P3P-Regular", "RPnP-Virtual"]
    stmt = "IPPE+HO consistently performs better than P3P-Random, P3P-Regular and RPnP-Virtual (Figure 6)."
    test = "At every n of E6-E8 and E18-E20, IPPE+HO's mean rotation error and mean translation error are lower than each of the three."
    why = c.missing(ep3, ["IPPE+HO", *p3p])
    if why:
        out.append(_claim("C26", "4.6", stmt, test, NOT_TESTED, why))
    else:
        k1, f1 = _compare_every(c, ep3, "IPPE+HO", p3p, "rot")
        k2, f2 = _compare_every(c, ep3, "IPPE+HO", p3p, "trans")
        out.append(
            _claim(
                "C26",
                "4.6",
                stmt,
                test,
                _status_all(k1 + k2, f1 + f2),
                f"{k1 + k2 - len(f1 + f2)} of {k1 + k2} comparisons hold",
                f1 + f2,
            )
        )
    stmt = "P3P-Random returns zero solutions 3-4% of the time depending on noise."
    test = "P3P-Random's share of trials without a solution, per experiment of E6-E8 and E18-E20, lies in [3%, 4%]."
    why = c.missing(ep3, ["P3P-Random"])
    if why:
        out.append(_claim("C27", "4.6", stmt, test, NOT_TESTED, why))
    else:
        fails, ev = [], []
        for e in ep3:
            p = c.r[e]["pooled"]["P3P-Random"]["rot"]
            rate = p["failures"] / max(1, p["failures"] + p["count"])
            ev.append(f"{e} {rate:.2%}")
            if not 0.03 <= rate <= 0.04:
                fails.append(f"{e}: {rate:.2%}")
        out.append(_claim("C27", "4.6", stmt, test, _status_all(len(ep3), fails), "rates: " + ", ".join(ev), fails))

    # ---- section 5.3.1: timing ----------------------------------------------------------------------------
    out += timing_claims(timing)
    return out


PAPER_TABLE12 = {  # ms, Matlab 2012a on an i7-3820 (Table 12)
    "IPPE+HO": {4: 0.150, 6: 0.387, 10: 0.398, 60: 0.420, 160: 0.494, 340: 0.555, 500: 0.602, 700: 0.657},
    "HDZh+DLT": {4: 0.261, 6: 0.497, 10: 0.517, 60: 0.527, 160: 0.605, 340: 0.669, 500: 0.715, 700: 0.771},
    "RPP-SP": {4: 11.101, 6: 14.211, 10: 22.444, 60: 51.260, 160: 138.508, 340: 258.100, 500: 408.362, 700: 483.992},
    "EPnP": {4: 1.012, 6: 0.883, 10: 0.929, 60: 1.024, 160: 1.705, 340: 2.853, 500: 3.760, 700: 4.849},
    "RPnP": {4: 0.940, 6: 0.965, 10: 1.011, 60: 1.475, 160: 2.908, 340: 5.659, 500: 9.205, 700: 13.905},
}


def timing_ratios(timing):
    """The ratios the paper quotes, measured: speed-ups of IPPE at n = 4 and growth n = 500 / n = 6."""
    med = timing["median_ms"]
    out = {"speedup_at_4": {}, "growth_500_over_6": {}}
    ippe = med.get("IPPE+HO", {})
    for o in ("EPnP", "RPnP", "RPP-SP", "HDZh+DLT"):
        if o in med and "4" in med[o] and "4" in ippe:
            out["speedup_at_4"][o] = med[o]["4"] / ippe["4"]
    for lab in timing.get("methods", list(med)):
        d = med.get(lab, {})
        if "500" in d and "6" in d:
            out["growth_500_over_6"][lab] = d["500"] / d["6"]
    return out


def timing_claims(timing):
    sec = "5.3.1"
    if not timing:
        return [_claim("T1", sec, "Timing claims of Table 12", "", NOT_TESTED, "timing was not run (--no-timing)")]
    med = timing["median_ms"]
    t12 = ["IPPE+HO", "HDZh+DLT", "RPP-SP", "EPnP", "RPnP"]
    miss = [m for m in t12 if m not in med]
    grid = [str(n) for n in timing["grid"]]
    out = []

    def need(*labs):
        m = [x for x in labs if x not in med]
        return f"method(s) {', '.join(m)} not available in this build" if m else None

    why = need(*t12)
    stmt = "IPPE+HO is the fastest method (of IPPE+HO, HDZh+DLT, RPP-SP, EPnP, RPnP)."
    test = "At every n of the grid, IPPE+HO's median time per call is the lowest of the five Table 12 methods."
    if why:
        out.append(_claim("T1", sec, stmt, test, NOT_TESTED, why))
    else:
        fails = []
        for n in grid:
            best = min(t12, key=lambda m: med[m][n])
            if best != "IPPE+HO":
                fails.append(f"n={n}: {best} {_fmt(med[best][n])} ms < IPPE+HO {_fmt(med['IPPE+HO'][n])} ms")
        out.append(
            _claim(
                "T1",
                sec,
                stmt,
                test,
                _status_all(len(grid), fails),
                f"fastest at {len(grid) - len(fails)} of {len(grid)} values of n",
                fails,
            )
        )
    stmt = "IPPE+HO is marginally faster than HDZh+DLT."
    test = "At every n, IPPE+HO's median time is lower than HDZh+DLT's (paper's ratio HDZh+DLT / IPPE+HO: 1.17-1.74)."
    why = need("IPPE+HO", "HDZh+DLT")
    if why:
        out.append(_claim("T2", sec, stmt, test, NOT_TESTED, why))
    else:
        rs = {n: med["HDZh+DLT"][n] / med["IPPE+HO"][n] for n in grid}
        fails = [f"n={n}: ratio {r:.2f}" for n, r in rs.items() if not r > 1]
        out.append(
            _claim(
                "T2",
                sec,
                stmt,
                test,
                _status_all(len(grid), fails),
                "HDZh+DLT / IPPE+HO: " + ", ".join(f"n={n} {r:.2f}" for n, r in rs.items()),
                fails,
            )
        )
    stmt = "At n = 4 IPPE is about 6.7x faster than EPnP, 6.2x faster than RPnP and 75x faster than RPP-SP."
    test = (
        "Direction: each measured ratio (median time of the other method / IPPE+HO's, n = 4) exceeds 1; "
        "magnitude: within a factor 2 of the paper's ratio. Confirmed if both hold for all three, partly if only "
        "the direction holds, not confirmed otherwise."
    )
    why = need("IPPE+HO", "EPnP", "RPnP", "RPP-SP")
    if why:
        out.append(_claim("T3", sec, stmt, test, NOT_TESTED, why))
    else:
        paper = {"EPnP": 6.7, "RPnP": 6.2, "RPP-SP": 75.0}
        rs = {o: med[o]["4"] / med["IPPE+HO"]["4"] for o in paper}
        direction = all(r > 1 for r in rs.values())
        mag = all(0.5 <= rs[o] / paper[o] <= 2.0 for o in paper)
        st = CONFIRMED if direction and mag else (PARTLY if direction else NOT_CONFIRMED)
        fails = [
            f"{o}: {rs[o]:.2f}x (paper {paper[o]}x)" for o in paper if not (rs[o] > 1 and 0.5 <= rs[o] / paper[o] <= 2)
        ]
        out.append(
            _claim(
                "T3",
                sec,
                stmt,
                test,
                st,
                "measured: " + ", ".join(f"{o} {rs[o]:.2f}x (paper {paper[o]}x)" for o in paper),
                fails,
            )
        )
    stmt = "RPP-SP is by far the slowest method."
    test = f"At every n, RPP-SP's median time is at least {BY_FAR:.0f}x that of every other Table 12 method."
    why = need(*t12)
    if why:
        out.append(_claim("T4", sec, stmt, test, NOT_TESTED, why))
    else:
        fails, ev = [], []
        for n in grid:
            nxt = max((m for m in t12 if m != "RPP-SP"), key=lambda m: med[m][n])
            r = med["RPP-SP"][n] / med[nxt][n]
            ev.append(f"n={n} {r:.1f}x over {nxt}")
            if not r >= BY_FAR:
                fails.append(f"n={n}: {r:.2f}x over {nxt}")
        out.append(_claim("T4", sec, stmt, test, _status_all(len(grid), fails), "; ".join(ev), fails))
    stmt = (
        "At n = 500 IPPE is only about 1.5x slower than at n = 6, EPnP and RPnP about 4.3x and 9.6x: IPPE's "
        "slope is considerably lower."
    )
    test = (
        "Direction: the growth ratio time(n = 500) / time(n = 6) of IPPE+HO is lower than those of EPnP and "
        "RPnP; magnitude: IPPE+HO's growth is within a factor 2 of the paper's 1.56x. Confirmed if both hold, "
        "partly if only the direction holds, not confirmed otherwise (as T3)."
    )
    why = need("IPPE+HO", "EPnP", "RPnP")
    if why:
        out.append(_claim("T5", sec, stmt, test, NOT_TESTED, why))
    else:
        g = {m: med[m]["500"] / med[m]["6"] for m in ("IPPE+HO", "EPnP", "RPnP")}
        ok = g["IPPE+HO"] < g["EPnP"] and g["IPPE+HO"] < g["RPnP"]
        mag = 0.5 <= g["IPPE+HO"] / 1.56 <= 2.0
        fails = ([] if ok else ["IPPE+HO's growth is not the lowest"]) + (
            [] if mag else [f"IPPE+HO's growth {g['IPPE+HO']:.2f}x is not within a factor 2 of 1.56x"]
        )
        out.append(
            _claim(
                "T5",
                sec,
                stmt,
                test,
                CONFIRMED if ok and mag else (PARTLY if ok else NOT_CONFIRMED),
                f"measured growth: IPPE+HO {g['IPPE+HO']:.2f}x (paper 1.56x), EPnP {g['EPnP']:.2f}x "
                f"(paper 4.26x), RPnP {g['RPnP']:.2f}x (paper 9.54x)",
                fails,
            )
        )
    del miss
    return out
