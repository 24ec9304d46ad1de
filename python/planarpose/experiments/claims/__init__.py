"""The claims of sections 4 and 5.3.1, each a function with a precise test evaluated on this run's
numbers, and the registry that runs them.

A claim function takes a :class:`ClaimContext` and a label map (the paper's label -> the label
measured) and returns a claim record. The registry runs every claim on the paper's methods — the
RPP-SP and EPnP the paper ran, from the RPnP toolbox — and reruns each claim that names RPP-SP or
EPnP with this project's variants (RPP-SP converged, EPnP+GN), attaching that outcome as the
record's ``variant``. Thresholds and statuses: :mod:`.common`.
"""

from __future__ import annotations

from . import homography, pnp, timing, virtual
from .common import STATUSES, ClaimContext, run_with_variants
from .timing import PAPER_TABLE12, TABLE12, timing_ratios, timing_source

#: Every claim, in the report's order (section 4.4, 4.5, 4.6, then 5.3.1).
REGISTRY = homography.CLAIMS + pnp.CLAIMS + virtual.CLAIMS + timing.CLAIMS


def evaluate(results: dict, timing: dict | None) -> list:
    """Every claim of the registry on this run, with its variant outcome where it has one."""
    return run_with_variants(REGISTRY, ClaimContext(results, timing))


__all__ = [
    "PAPER_TABLE12",
    "REGISTRY",
    "STATUSES",
    "TABLE12",
    "evaluate",
    "timing_ratios",
    "timing_source",
]
