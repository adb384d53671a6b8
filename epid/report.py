"""``report.html``: one self-contained page that sets the paper's numbers beside epid's.

The page embeds its figures as base64 PNG, so it can be mailed or archived as one file.
A small script at the end counts the images that decoded and writes the count into the
page title (``epid report: images 7/7``); the Chromium test reads it back.
"""

from __future__ import annotations

import base64
import html
import math
from dataclasses import dataclass, field
from pathlib import Path

from epid.units import to_display


@dataclass(frozen=True)
class Comparison:
    """One quantity: the paper's value (None when the paper prints none) beside epid's (SI)."""

    quantity: str
    unit: str  # SI unit of both values
    paper: float | None
    epid: float | None
    source: str = ""  # where epid's number came from (command and log)
    note: str = ""
    bound: bool = False  # the paper's number is an upper bound on |epid|, not a value

    def difference(self) -> tuple[str, str]:
        """(absolute difference in display units, relative difference in %); for a bound,
        ("within", "") or ("exceeds by ...", "")."""
        if self.paper is None or self.epid is None:
            return "", ""
        if self.bound:
            over, _ = to_display(abs(self.epid) - self.paper, self.unit)
            return ("within" if over <= 0 else f"exceeds by {over:.4g}"), ""
        d, _ = to_display(self.epid - self.paper, self.unit)
        rel = (
            "" if self.paper == 0 else f"{100 * (self.epid - self.paper) / abs(self.paper):+.1f} %"
        )
        return f"{d:+.4g}", rel


@dataclass(frozen=True)
class Verdict:
    """A check and its outcome: ``passed`` True/False, or None when it was not run
    (``missing`` then names the tools that were not installed, if that was the reason)."""

    check: str
    figure: str
    passed: bool | None
    detail: str = ""
    missing: tuple[str, ...] = ()


@dataclass
class Report:
    title: str
    intro: str = ""
    comparisons: list[Comparison] = field(default_factory=list)
    verdicts: list[Verdict] = field(default_factory=list)
    figures: list[tuple[str, Path]] = field(default_factory=list)  # (caption, PNG)
    notes: list[str] = field(default_factory=list)


def _num(value: float | None, unit: str) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "&ndash;"
    shown, _ = to_display(value, unit)
    return f"{shown:.4g}"


_CSS = """
body { font-family: system-ui, sans-serif; max-width: 60rem; margin: 2rem auto; padding: 0 1rem;
       color: #222; line-height: 1.45; }
h1 { font-size: 1.6rem; } h2 { font-size: 1.2rem; margin-top: 2rem; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; width: 100%; font-size: 0.92rem; }
th, td { text-align: left; padding: 0.25rem 0.5rem; border-bottom: 1px solid #eee;
         vertical-align: top; }
td.n { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
.pass { color: #17702a; font-weight: 600; } .fail { color: #b00020; font-weight: 600; }
.skip { color: #777; } figure { margin: 1.5rem 0; } img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.9rem; color: #555; } .src { color: #666; font-size: 0.85rem; }
"""

_SCRIPT = """
<script>
window.addEventListener('load', function () {
  var imgs = document.getElementsByTagName('img'), ok = 0;
  for (var i = 0; i < imgs.length; i++) {
    if (imgs[i].complete && imgs[i].naturalWidth > 0) { ok++; }
  }
  document.title = 'epid report: images ' + ok + '/' + imgs.length;
});
</script>
"""


def render(report: Report) -> str:
    """The report as HTML text (figures embedded)."""
    e = html.escape
    out = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{e(report.title)}</title>",
        f"<style>{_CSS}</style></head><body>",
        f"<h1>{e(report.title)}</h1>",
    ]
    if report.intro:
        out.append(f"<p>{e(report.intro)}</p>")
    if report.comparisons:
        out += [
            "<h2>The paper's numbers beside epid's</h2>",
            "<table><tr><th>quantity</th><th>unit</th><th>paper</th><th>epid</th>"
            "<th>difference</th><th>%</th><th>from</th></tr>",
        ]
        for c in report.comparisons:
            d_abs, d_rel = c.difference()
            _, unit = to_display(1.0, c.unit)
            note = f"<br><span class='src'>{e(c.note)}</span>" if c.note else ""
            out.append(
                f"<tr><td>{e(c.quantity)}{note}</td><td>{e(unit)}</td>"
                f"<td class='n'>{_num(c.paper, c.unit)}</td>"
                f"<td class='n'>{_num(c.epid, c.unit)}</td>"
                f"<td class='n'>{e(d_abs)}</td><td class='n'>{e(d_rel)}</td>"
                f"<td class='src'>{e(c.source)}</td></tr>"
            )
        out.append("</table>")
    if report.verdicts:
        out += ["<h2>Checks</h2>", "<table><tr><th>check</th><th>figure</th><th>verdict</th></tr>"]
        for v in report.verdicts:
            cls, word = {
                True: ("pass", "pass"),
                False: ("fail", "FAIL"),
                None: ("skip", "not run"),
            }[v.passed]
            detail = f"<br><span class='src'>{e(v.detail)}</span>" if v.detail else ""
            out.append(
                f"<tr><td>{e(v.check)}{detail}</td><td>{e(v.figure)}</td>"
                f"<td class='{cls}'>{word}</td></tr>"
            )
        out.append("</table>")
    if report.figures:
        out.append("<h2>Figures</h2>")
        for caption, path in report.figures:
            data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
            out.append(
                f"<figure><img alt='{e(caption)}' src='data:image/png;base64,{data}'>"
                f"<figcaption>{e(caption)}</figcaption></figure>"
            )
    if report.notes:
        out.append("<h2>Notes</h2><ul>")
        out += [f"<li>{e(n)}</li>" for n in report.notes]
        out.append("</ul>")
    out += [_SCRIPT, "</body></html>"]
    return "\n".join(out) + "\n"


def write_report(report: Report, path: Path) -> Path:
    path = Path(path)
    path.write_text(render(report), encoding="utf-8")
    return path
