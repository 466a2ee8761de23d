"""Write a Reproduction as a report folder: report.md, self-contained report.html, results.json, PNGs."""

from __future__ import annotations

import base64
import html
import json
import platform
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

from .._version import __version__
from ..results import _plain
from .reproduce import Reproduction, summary_lines

if TYPE_CHECKING:  # matplotlib is the [report] extra: imported only where figures are drawn
    from matplotlib.figure import Figure

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;max-width:1100px;margin:2em auto;
padding:0 1em;color:#222;line-height:1.45}
h1{font-size:1.7em}h2{margin-top:2em;border-bottom:1px solid #ddd}h3{margin-top:1.6em}
table{border-collapse:collapse;margin:.5em 0;font-size:.92em}
td,th{border:1px solid #ccc;padding:.25em .6em;text-align:right}td:first-child,td:nth-child(2),th{text-align:left}
th{background:#f2f4f7}tr.diff td{background:#fff4e0}p.note{color:#555;font-size:.9em;margin-top:.2em}
figure{margin:1.2em 0}figure img{max-width:100%;border:1px solid #eee}figcaption{color:#444;font-size:.92em}
code{background:#f4f4f4;padding:0 .2em}
"""

# Figure file name -> caption; the order is the report's.
CAPTIONS = {
    "fig06_reachable_areas.png": "Fig. 6: reachable fingertip areas of the four cases (Res 1), hand frame, hand lengths.",
    "fig08a_ratio_vs_resolution.png": "Fig. 8(a): Case 4 alignment detection ratio vs resolution (eps 1e-5).",
    "fig08b_ratio_vs_eps.png": "Fig. 8(b): Case 1 alignment detection ratio vs eps, ours beside the paper's values.",
    "fig10_alignment_regions.png": "Fig. 10: fingertips of detected alignment configurations per case (eps 1e-5).",
    "fig11_lateral_spans.png": "Fig. 11: lateral pinch detection ratio per span (Res 1, eps 1e-5).",
    "fig12_tip_regions.png": "Fig. 12: fingertips of detected tip-pinch configurations, Case 1 (Res 1).",
    "fig13_tip_spans.png": "Fig. 13: tip pinch detection ratio per span and finger, four cases (Res 1).",
    "table12_comparison.png": "Table 12 as bars: ours beside the paper's.",
    "table15_comparison.png": "Table 15 as bars: ours beside the paper's.",
}


def render_figures(rep: Reproduction) -> dict[str, Figure]:
    """Draw the report's figures (matplotlib Figures keyed by file name)."""
    from . import figures as F

    ev = rep.evaluations
    out: dict[str, Figure] = {
        "fig06_reachable_areas.png": F.reachable_areas(rep.hands, resolution="res1"),
        "fig08a_ratio_vs_resolution.png": F.ratio_vs_resolution(ev["fig8a"], pinch="alignment"),
        "fig08b_ratio_vs_eps.png": F.ratio_vs_eps(ev["fig8b"], pinch="alignment",
                                                  paper=rep.data["fig8b"]["paper"]),
        "fig10_alignment_regions.png": F.detected_regions_cases(rep.hands, ev["alignment"], pinch="alignment"),
        "fig11_lateral_spans.png": F.span_bars(ev["lateral"], pinch="lateral"),
        "fig12_tip_regions.png": F.detected_regions(rep.hands["case1"], ev["tip"]["case1"], pinch="tip"),
        "fig13_tip_spans.png": F.span_bars(ev["tip"], pinch="tip"),
        "table12_comparison.png": F.paper_comparison(rep.data["table12"]["ours"], rep.data["table12"]["paper"],
                                                     title="Table 12: detected configurations", unit="configurations"),
        "table15_comparison.png": F.paper_comparison(rep.data["table15"]["ours"], rep.data["table15"]["paper"],
                                                     title="Table 15: tip pinch", unit="%"),
    }
    out.update(converged_figures(rep))
    return out


def converged_figures(rep: Reproduction) -> dict[str, Figure]:
    """The figures of the section "converged measures" (none without the section)."""
    if rep.converged is None:
        return {}
    from . import figures_converged as C

    data = rep.converged.data
    out: dict[str, Figure] = {}
    if "resolution_sweep" in data:
        out[C.RESOLUTION_FIGURE] = C.alignment_vs_resolution(data["resolution_sweep"])
    if "tip_spans" in data:
        out[C.SPAN_FIGURE] = C.tip_spans(data["tip_spans"])
    return out


def _captions(rep: Reproduction) -> dict[str, str]:
    """Every figure's caption: the paper's figures', then the converged section's."""
    if rep.converged is None:
        return dict(CAPTIONS)
    from .figures_converged import captions

    data = rep.converged.data
    cfg = rep.converged.config
    return {**CAPTIONS, **captions(data.get("resolution_sweep"), data.get("tip_spans"), cfg.samples, cfg.tip_samples)}


def _is_converged(name: str) -> bool:
    return name.startswith("converged_")


def write_report(rep: Reproduction, out_dir: str | Path, figures: Mapping[str, Figure] | None = None) -> list[Path]:
    """Write the report folder; returns the paths written."""
    out = Path(out_dir)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    written = []
    figures = render_figures(rep) if figures is None else figures
    pngs = {}
    for name, fig in figures.items():
        path = out / "figures" / name
        fig.savefig(path, dpi=120)
        pngs[name] = path
        written.append(path)
    meta = {
        "handpinch": __version__,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "quick": rep.quick,
    }
    results = {"meta": meta, "tables": rep.data, "timing_s": rep.timing_s}
    if rep.converged is not None:
        results["converged"] = {**rep.converged.data, "timing_s": rep.converged.timing_s}
    (out / "results.json").write_text(json.dumps(_plain(results), indent=2), encoding="utf-8")
    written.append(out / "results.json")
    (out / "report.md").write_text(_markdown(rep, meta, pngs), encoding="utf-8")
    written.append(out / "report.md")
    (out / "report.html").write_text(_html(rep, meta, pngs), encoding="utf-8")
    written.append(out / "report.html")
    return written


def _intro(rep: Reproduction) -> str:
    mode = ("Quick mode: alignment at Res 1, so Tables 12 and 13 are not comparable with the paper's Res 3 values."
            if rep.quick else "Alignment at the paper's Res 3.")
    return ("Kang et al., \"A Kinematic Framework for Screening Candidate Pinch Configurations in Robotic Hand "
            "Design without Object or Contact Models\", IEEE Access 2026, computed again by handpinch from the "
            f"generated URDFs (urdf/case1..4.urdf). {mode} Readings of the paper's ambiguities are documented in "
            "docs/reproduction.md.")


_CONVERGED_INTRO = (
    "Beyond the paper: the converged measure (docs/measures.md) is the fraction of a digit's continuous "
    "joint box (scrambled-Sobol samples) from which the pinch can be formed with some configuration of the "
    "partner in its continuous box; the partner's grid only seeds the search. Each value is ratio ± standard "
    "error [lower, upper]: the ratio is the lower bound (a partner configuration was found), the upper bound "
    "counts the samples not excluded by Lipschitz bounds over the seed grid's cells, halved where that "
    "decides. The paper's measure and "
    "Tables 11-15 above are unchanged.")


def _markdown(rep: Reproduction, meta: dict, pngs: dict[str, Path]) -> str:
    caps = _captions(rep)
    parts = ["# handpinch: reproduction of Kang et al. (IEEE Access 2026)", "", _intro(rep), "",
             "## Summary", "", *[f"- {line}" for line in summary_lines(rep)], "", "## Tables", ""]
    parts += [t.to_markdown() for t in rep.tables.values()]
    parts += ["## Figures", ""]
    for name in pngs:
        if not _is_converged(name):
            parts += [f"![{caps.get(name, name)}](figures/{name})", "", f"*{caps.get(name, name)}*", ""]
    if rep.converged is not None:
        parts += ["## Converged measures", "", _CONVERGED_INTRO, ""]
        parts += [t.to_markdown() for t in rep.converged.tables.values()]
        for name in filter(_is_converged, pngs):
            parts += [f"![{caps.get(name, name)}](figures/{name})", "", f"*{caps.get(name, name)}*", ""]
    parts += ["## Run", "", "```", _command(rep), "```", "",
              "```", json.dumps(meta, indent=2), "```", ""]
    return "\n".join(parts)


def _command(rep: Reproduction) -> str:
    full = rep.converged is not None and "res4" in rep.converged.config.sweep_resolutions and not rep.quick
    return f"handpinch reproduce{' --quick' if rep.quick else ''}{' --full' if full else ''}"


def _html_figures(pngs: Mapping[str, Path], caps: Mapping[str, str]) -> str:
    figs = []
    for name, path in pngs.items():
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        cap = html.escape(caps.get(name, name))
        figs.append(f"<figure><img alt='{cap}' src='data:image/png;base64,{data}'><figcaption>{cap}</figcaption></figure>")
    return "".join(figs)


def _html(rep: Reproduction, meta: dict, pngs: dict[str, Path]) -> str:
    caps = _captions(rep)
    tables = "".join(t.to_html() for t in rep.tables.values())
    figs = _html_figures({k: v for k, v in pngs.items() if not _is_converged(k)}, caps)
    converged = ""
    if rep.converged is not None:
        converged = (f"<h2>Converged measures</h2><p>{html.escape(_CONVERGED_INTRO)}</p>"
                     + "".join(t.to_html() for t in rep.converged.tables.values())
                     + _html_figures({k: v for k, v in pngs.items() if _is_converged(k)}, caps))
    summary = "".join(f"<li>{html.escape(line)}</li>" for line in summary_lines(rep))
    return (
        "<!doctype html><html lang='en'><head><meta charset='utf-8'>"
        "<title>handpinch reproduction report</title>"
        f"<style>{_CSS}</style></head><body>"
        "<h1>handpinch: reproduction of Kang et al. (IEEE Access 2026)</h1>"
        f"<p>{html.escape(_intro(rep))}</p><h2>Summary</h2><ul>{summary}</ul>"
        f"<h2>Tables</h2><p class='note'>Rows that differ from the paper are shaded.</p>{tables}"
        f"<h2>Figures</h2>{figs}{converged}"
        f"<h2>Run</h2><pre>{html.escape(json.dumps(meta, indent=2))}</pre></body></html>"
    )
