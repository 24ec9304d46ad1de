"""The table of simulation experiments E1-E29 of Collins & Bartoli (IJCV 2014), section 4.

Each :class:`Experiment` fixes f, w, n, sigma_I, sigma_M, the point layout and the mode, except
for one swept variable. The paper gives the range of the swept variable (Tables 2, 8, 9, 10)
but not the grid of values plotted in Figures 1-5; the grids below are our choice and are
stated in the report.

Table 8 versus the text of section 4.5: the sentence "There are 6 for n = 4 -> 10 (E6-E11) and
6 for n = 8 -> 50 (E12-E17)" contradicts Table 8, section 4.5.1 ("Medium to large n ... The
results for experiments E6-E11 are shown in Figure 2") and section 4.5.2 (small n, Figure 3,
"Experiments E12-E17 suggest that IPPE+HO should not be used when n < 6"). We follow Table 8
and sections 4.5.1/4.5.2: E6-E11 sweep n = 8 -> 50 and E12-E17 sweep n = 4 -> 10.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

F = 800.0
WIDTH, HEIGHT = 640, 480
TAU_A = 5.0

#: Grids of the swept variables (our choice: the paper gives only the ranges).
N_SMALL = (4, 5, 6, 7, 8, 9, 10)
N_MEDIUM = (8, 10, 15, 20, 25, 30, 40, 50)


@dataclass(frozen=True)
class MethodSpec:
    """One compared method: a label as in the paper, a planarpose method name and its options."""

    label: str
    method: str
    options: tuple = ()  # sorted (key, value) pairs passed to planarpose.estimate

    @property
    def opts(self) -> dict:
        return dict(self.options)


def _spec(label, method, **opts):
    return MethodSpec(label, method, tuple(sorted(opts.items())))


HE_METHODS = ("dlt", "taubin", "ho", "mlgn", "stgn")
HE_LABEL = {"dlt": "DLT", "taubin": "TAUB", "ho": "HO", "mlgn": "MLGN", "stgn": "STGN"}
PHD_POSE = (("IPPE", "ippe"), ("HDZh", "hd_zhang"), ("HDSt", "hd_sturm"))

#: E1-E5: IPPE, HDZh and HDSt under each homography estimator.
PHD_METHODS = tuple(_spec(f"{lab}+{HE_LABEL[he]}", name, homography=he) for lab, name in PHD_POSE for he in HE_METHODS)

IPPE_HO = _spec("IPPE+HO", "ippe", homography="ho")
#: RPP-SP and EPnP as the paper ran them: the RPnP toolbox's code (planarpose's rpp_sp, epnp).
RPP_SP = _spec("RPP-SP", "rpp_sp")
EPNP = _spec("EPnP", "epnp")
#: This project's stronger versions, shown beside them: RPP-SP iterated to convergence, EPnP with
#: principal-axis control points, normalisation and Gauss-Newton on beta.
RPP_SP_CONVERGED = _spec("RPP-SP converged", "rpp_sp_converged")
EPNP_GN = _spec("EPnP+GN", "epnp_gn")
RPNP = _spec("RPnP", "rpnp")
HDZH_DLT = _spec("HDZh+DLT", "hd_zhang", homography="dlt")
#: The paper's GEOMREF, computed in the harness (refine.py): the lowest-cost candidate of the
#: compared non-iterative methods, refined on the ML cost (sigma_M = 0) or the symmetric transfer
#: error (sigma_M > 0). Method names starting with "harness:" are not planarpose methods.
GEOMREF = _spec("GEOMREF", "harness:geomref")
#: planarpose's own geomref (pools IPPE, HDZh, HDSt only; always the reprojection error).
GEOMREF_LIB = _spec("GEOMREF (planarpose)", "geomref")
#: Non-iterative methods of section 4.5 as the paper compared them; GEOMREF starts from the best
#: of their candidates (GEOMREF is the iterative gold standard).
PNP_NONITER = (IPPE_HO, RPP_SP, EPNP, RPNP, HDZH_DLT)
#: The variants each paper baseline is also run as (the paper's label -> this project's spec).
VARIANTS = {RPP_SP.label: RPP_SP_CONVERGED, EPNP.label: EPNP_GN}
PNP_METHODS = PNP_NONITER + tuple(VARIANTS.values()) + (GEOMREF, GEOMREF_LIB)

#: Section 4.6: P3P on virtual correspondences predicted by the HO homography.
P3P_METHODS = (
    _spec("P3P-Random", "p3p_random", homography="ho"),
    _spec("P3P-Regular", "p3p_regular", homography="ho"),
    _spec("RPnP-Virtual", "rpnp_virtual", homography="ho"),
)


@dataclass(frozen=True)
class Experiment:
    name: str
    figure: int  # the paper's figure showing it
    table: str  # the paper's table giving its parameters
    sweep: str  # "sigma_i" | "sigma_m" | "n" | "w"
    values: tuple
    w: float = 300.0
    n: int = 10
    sigma_i: float = 0.0
    sigma_m: float = 0.0
    corners: bool = False  # four points on the corners, the rest uniform (E18-E29)
    mode: int = 1
    methods: tuple = field(default=PNP_METHODS)
    f: float = F

    @property
    def number(self) -> int:
        return int(self.name[1:])

    def params_at(self, value) -> dict:
        """f, w, n, sigma_i, sigma_m at one value of the swept variable."""
        p = dict(f=self.f, w=self.w, n=self.n, sigma_i=self.sigma_i, sigma_m=self.sigma_m)
        p[self.sweep] = value
        p["n"] = int(p["n"])
        return p

    def describe(self) -> dict:
        d = dataclasses.asdict(self)
        d["methods"] = [(m.label, m.method, list(m.options)) for m in self.methods]
        return d


SWEEP_LABEL = {"sigma_i": "σ_I (pixels)", "sigma_m": "σ_M (model units)", "n": "n", "w": "w"}


def _experiment(name, fig, table, sweep, values, **kw):
    return Experiment(name, fig, table, sweep, tuple(values), **kw)


def _build() -> dict:
    ex = [
        # Table 2 (Mode 1, IPPE vs PHD under five homography estimators), Figure 1.
        _experiment("E1", 1, "2", "sigma_i", (0, 1, 2, 3, 4, 5, 6), w=200, n=10, methods=PHD_METHODS),
        _experiment("E2", 1, "2", "n", (5, 10, 15, 20, 25, 30, 35, 40), w=300, sigma_i=2, methods=PHD_METHODS),
        _experiment("E3", 1, "2", "w", (200, 250, 300, 350, 400), n=12, sigma_i=3, methods=PHD_METHODS),
        _experiment("E4", 1, "2", "sigma_m", (0, 1, 2, 3, 4, 5, 6, 7), w=250, n=15, sigma_i=3.5, methods=PHD_METHODS),
        _experiment("E5", 1, "2", "sigma_m", (0, 1, 2, 3, 4, 5), w=350, n=8, sigma_i=3.5, methods=PHD_METHODS),
    ]
    # Table 8, E6-E11: n = 8 -> 50, Figure 2; E12-E17: n = 4 -> 10, Figure 3 (see module doc).
    noise8 = ((0.5, 0), (3, 0), (8, 0), (2, 0.5), (2, 3), (2, 8))
    for k, (si, sm) in enumerate(noise8):
        extra = P3P_METHODS if k < 3 else ()
        ex.append(
            _experiment(f"E{6 + k}", 2, "8", "n", N_MEDIUM, w=300, sigma_i=si, sigma_m=sm, methods=PNP_METHODS + extra)
        )
    for k, (si, sm) in enumerate(noise8):
        ex.append(_experiment(f"E{12 + k}", 3, "8", "n", N_SMALL, w=300, sigma_i=si, sigma_m=sm))
    # Table 9, E18-E23: four points on the corners, w = 100, Figure 4.
    noise9 = ((0.5, 0), (2, 0), (5, 0), (2, 0.5), (2, 1), (2, 3))
    for k, (si, sm) in enumerate(noise9):
        extra = P3P_METHODS if k < 3 else ()
        ex.append(
            _experiment(
                f"E{18 + k}",
                4,
                "9",
                "n",
                N_SMALL,
                w=100,
                sigma_i=si,
                sigma_m=sm,
                corners=True,
                methods=PNP_METHODS + extra,
            )
        )
    # Table 10, E24-E29: Mode 2, corners, w = 50, Figure 5.
    t10 = (((4, 10), 0.5, 0), ((4, 10), 1, 0), ((8, 40), 2, 0), ((8, 10), 1, 0.5), ((4, 10), 1, 1), ((4, 10), 1, 2))
    grids = {(4, 10): N_SMALL, (8, 40): (8, 10, 15, 20, 30, 40), (8, 10): (8, 9, 10)}
    for k, (rng, si, sm) in enumerate(t10):
        ex.append(
            _experiment(f"E{24 + k}", 5, "10", "n", grids[rng], w=50, sigma_i=si, sigma_m=sm, corners=True, mode=2)
        )
    return {e.name: e for e in ex}


EXPERIMENTS = _build()
#: Section 4.6 / Figure 6 uses these experiments' samples for the P3P comparison.
P3P_EXPERIMENTS = ("E6", "E7", "E8", "E18", "E19", "E20")


def all_names() -> list:
    return list(EXPERIMENTS)
