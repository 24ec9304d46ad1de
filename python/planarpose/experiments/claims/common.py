"""What every claim test shares: thresholds, statuses, the record of a claim, and comparisons of
methods on this run's statistics with paired z-scores.

Thresholds are fixed here, once, before looking at any result, and stated in the report:
"close to" means within CLOSE (10 %), "as well as or better" means at most AS_GOOD (5 %) worse,
"significantly worse" means at least SIGNIF times (1.5x) the error, "by far" at least BY_FAR
times (3x), and differences below MEASURABLE (1 %) are "no measurable difference". Statuses are
decided on point estimates (means or medians over the trials of one swept value, or pooled over
the sweep where stated); paired z-scores of mean differences are reported beside them so that a
violation within sampling noise can be told from a real one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

CLOSE = 1.10
AS_GOOD = 1.05
SIGNIF = 1.5
BY_FAR = 3.0
MEASURABLE = 1.01

CONFIRMED = "confirmed"
PARTLY = "partly confirmed"
NOT_CONFIRMED = "not confirmed"
NOT_TESTED = "not tested"
UNMEASURABLE = "no measurable difference"
STATUSES = (CONFIRMED, PARTLY, NOT_CONFIRMED, UNMEASURABLE, NOT_TESTED)

#: The paper's labels of the compared methods. A claim names methods through a label map, so
#: that the same test can be rerun with this project's variants of the paper's baselines.
PAPER_LABELS = ("IPPE+HO", "RPP-SP", "EPnP", "RPnP", "HDZh+DLT", "GEOMREF")


def fmt(x) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    if abs(x) >= 100:
        return f"{x:.0f}"
    if abs(x) >= 10:
        return f"{x:.1f}"
    if abs(x) >= 0.01:
        return f"{x:.3f}"
    return f"{x:.2e}"


class Labels(dict):
    """The paper's label -> the label of the run measured in its place (identity by default).
    Records which labels a claim looked up, so the registry knows which claims a variant of a
    baseline can change."""

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        self.used = set()

    def __getitem__(self, key):
        self.used.add(key)
        return super().get(key, key)

    def others(self, *labels):
        return [self[x] for x in labels]


class ClaimContext:
    """This run's results (experiment name -> aggregate) and timing, with accessors."""

    def __init__(self, results, timing):
        self.r = results or {}
        self.timing = timing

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

    def solutions(self, e, lab, vi):
        """Trials by number of candidates returned (index k: k candidates, 0: failed)."""
        return self.r[e]["per_value"][vi]["stats"][lab].get("solutions")

    def pooled(self, e, lab, metric="rot", stat="mean"):
        return self.r[e]["pooled"][lab][metric][stat]

    def values(self, e):
        return self.r[e]["values"]

    def paired_z(self, e, a, b, metric, vi=None):
        """Paired z-score of err(a) - err(b) at value index vi (pooled over the sweep if None)."""
        paired = self.r[e]["pooled_paired"] if vi is None else self.r[e]["per_value"][vi].get("paired")
        return paired_z(paired, a, b, metric)


def paired_z(paired, a, b, metric):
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


def record(cid, section, statement, test, status, evidence, fails=None):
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


def status_of(checked, fails):
    return CONFIRMED if not fails else (NOT_CONFIRMED if len(fails) == checked else PARTLY)


@dataclass
class Comparison:
    """Outcome of comparing one method against others over experiments and swept values."""

    checked: int = 0
    fails: list = field(default_factory=list)
    sig_holds: int = 0  # holding mean comparisons with paired z < -2
    noise_fails: int = 0  # violated mean comparisons with paired |z| < 2

    def __iadd__(self, other):
        self.checked += other.checked
        self.fails += other.fails
        self.sig_holds += other.sig_holds
        self.noise_fails += other.noise_fails
        return self

    @property
    def status(self):
        return status_of(self.checked, self.fails)

    def evidence(self, with_z=True):
        ev = f"{self.checked - len(self.fails)} of {self.checked} comparisons hold"
        if with_z:
            ev += f" ({self.sig_holds} of the holding ones by more than 2 paired standard errors"
            ev += (
                f"; {self.noise_fails} of the {len(self.fails)} violations within 2 standard errors)"
                if self.fails
                else ")"
            )
        return ev


def compare_every(ctx, exps, a, others, metric="rot", stat="mean", cond=None, factor=1.0):
    """stat(a) < factor * stat(b) for every b in others at every value (cond filters values);
    factor > 1 reads "at most factor times", factor < 1 "at most factor times, strictly less".
    Mean comparisons carry the paired z-score of the difference."""
    out = Comparison()
    for e in exps:
        for vi, v in enumerate(ctx.values(e)):
            if cond is not None and not cond(v):
                continue
            xa = ctx.stat(e, a, vi, metric, stat)
            for b in others:
                xb = ctx.stat(e, b, vi, metric, stat)
                out.checked += 1
                ok = factor * xb > xa if factor == 1.0 else xa <= factor * xb
                z = ctx.paired_z(e, a, b, metric, vi) if stat == "mean" else None
                if not (math.isfinite(xa) and math.isfinite(xb) and ok):
                    zs = f" (paired z = {z:+.1f})" if z is not None else ""
                    out.fails.append(f"{e} {ctx.r[e]['sweep']}={v}: {a} {fmt(xa)} vs {b} {fmt(xb)}{zs}")
                    if z is not None and abs(z) < 2:
                        out.noise_fails += 1
                elif z is not None and z < -2:
                    out.sig_holds += 1
    return out


def every_claim(ctx, cid, section, statement, test, exps, a, others, metric="rot", stat="mean", cond=None, factor=1.0):
    """A claim that is exactly one :func:`compare_every`."""
    why = ctx.missing(exps, [a, *others])
    if why:
        return record(cid, section, statement, test, NOT_TESTED, why)
    cmp = compare_every(ctx, exps, a, others, metric, stat, cond, factor)
    return record(cid, section, statement, test, cmp.status, cmp.evidence(stat == "mean"), cmp.fails)


def ratio_claim(cid, section, statement, test, measured: dict, paper: dict, unit="x"):
    """Direction (every measured ratio > 1) and magnitude (within a factor 2 of the paper's):
    confirmed if both hold, partly if only the direction does, not confirmed otherwise."""
    direction = all(r > 1 for r in measured.values())
    magnitude = all(0.5 <= measured[k] / paper[k] <= 2.0 for k in paper)
    status = CONFIRMED if direction and magnitude else (PARTLY if direction else NOT_CONFIRMED)
    fails = [
        f"{k}: {measured[k]:.2f}{unit} (paper {paper[k]}{unit})"
        for k in paper
        if not (measured[k] > 1 and 0.5 <= measured[k] / paper[k] <= 2)
    ]
    evidence = "measured: " + ", ".join(f"{k} {measured[k]:.2f}{unit} (paper {paper[k]}{unit})" for k in paper)
    return record(cid, section, statement, test, status, evidence, fails)


def run_with_variants(fns, ctx) -> list:
    """Every claim function on the paper's methods; a claim that looked up RPP-SP or EPnP is run
    again with this project's variants of them, and that outcome attached as ``variant``."""
    from ..experiments import VARIANTS

    variant = {paper: spec.label for paper, spec in VARIANTS.items()}
    out = []
    for fn in fns:
        paper = Labels()
        rec = fn(ctx, paper)
        if paper.used & set(variant):
            alt = fn(ctx, Labels(variant))
            rec["variant"] = {
                "labels": {k: v for k, v in variant.items() if k in paper.used},
                "status": alt["status"],
                "evidence": alt["evidence"],
            }
        out.append(rec)
    return out
