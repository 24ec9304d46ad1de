"""Outputs of a reproduction run: data (CSV, JSON), figures (PNG) and the document (Markdown and
HTML, with the claims table the README quotes)."""

from __future__ import annotations

from pathlib import Path

from ..claims import timing_ratios, timing_source
from .content import build_report, claims_table
from .data import CSV_COLUMNS, TIMING_COLUMNS, write_csv, write_json, write_timing_csv
from .figures import make_figures


def write_all(out, run_info, results, timing, claims):
    """Every output of a run into ``out``; returns the figure names."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "results.csv", results)
    if timing:
        write_timing_csv(out / "timing.csv", timing)
    med, _grid, source = timing_source(timing)
    write_json(
        out / "results.json",
        {
            "run": run_info,
            "experiments": results,
            "timing": timing,
            "timing_ratios": {"source": source, **timing_ratios(med)} if med else None,
            "claims": claims,
        },
    )
    figures = make_figures(out, results, timing)
    doc = build_report(run_info, results, timing, claims, figures)
    (out / "report.md").write_text(doc.markdown())
    (out / "report.html").write_text(doc.html("planarpose reproduction of Collins & Bartoli (2014)"))
    (out / "CLAIMS_TABLE.md").write_text(claims_table(claims, run_info))
    return figures


__all__ = ["CSV_COLUMNS", "TIMING_COLUMNS", "write_all"]
