"""``report.html``: one self-contained page that leads with the answer.

Order: a one-screen summary (:class:`Summary`: one sentence of verdict, the rig's
identified values beside the paper's, each controller's closed loop on the simulator in
a sentence, the C checks' count), then the figures, then the details (every number
beside the paper's, every check, the notes).

The page embeds its figures as base64 PNG, so it can be mailed or archived as one file.
A small script at the end counts the images that decoded and measures the summary, and
writes both into the page title (``epid report: images 7/7; summary 0-512 of 800 px``);
the Chromium test reads it back at a 1280x800 window.
"""

from __future__ import annotations

import base64
import html
import math
from dataclasses import dataclass, field
from pathlib import Path

from epid.units import fmt, fmt_step, quantity_of, to_display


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
    summary: str = ""  # its short name in the summary (an identified value of the rig)
    step: float | None = None  # the quantisation of epid's value (an ADC count) [unit]

    def shown(self, value: float) -> str:
        """``value`` (SI) in the display unit, without it: to the count for a quantised
        value (:func:`epid.units.fmt_step`), else 4 significant digits."""
        shown, _ = to_display(value, self.unit, quantity_of(self.quantity))
        if self.step is None:
            return fmt(shown)
        return fmt_step(shown, to_display(self.step, self.unit, quantity_of(self.quantity))[0])

    def difference(self) -> tuple[str, str]:
        """(absolute difference in display units, relative difference in %); for a bound,
        ("within", "") or ("exceeds by ...", "")."""
        if self.paper is None or self.epid is None:
            return "", ""
        if self.bound:
            over = abs(self.epid) - self.paper
            return ("within" if over <= 0 else f"exceeds by {self.shown(over)}"), ""
        d = self.epid - self.paper
        rel = (
            "" if self.paper == 0 else f"{100 * (self.epid - self.paper) / abs(self.paper):+.1f} %"
        )
        return ("+" if d >= 0 else "") + self.shown(d), rel


@dataclass(frozen=True)
class Verdict:
    """A check and its outcome: ``passed`` True/False, or None when it was not run
    (``missing`` then names the tools that were not installed, if that was the reason)."""

    check: str
    figure: str
    passed: bool | None
    detail: str = ""
    missing: tuple[str, ...] = ()


@dataclass(frozen=True)
class Sentence:
    """A line of the summary and whether it is good news (True), bad (False) or neither."""

    text: str
    ok: bool | None = None


@dataclass(frozen=True)
class Summary:
    """The report's first screen.

    verdict : Sentence              the answer, in one sentence
    identified : list[Comparison]   the rig's identified values beside the paper's
    controllers : list[Sentence]    each controller's closed loop on the simulator
    checks : Sentence               the C checks' count (as ``epid export-c --check``)
    exports : list[Sentence]        each exported controller's verdict and figures, the
                                    ones to flash first (shown right under the verdict)
    """

    verdict: Sentence
    identified: list[Comparison] = field(default_factory=list)
    controllers: list[Sentence] = field(default_factory=list)
    checks: Sentence | None = None
    exports: list[Sentence] = field(default_factory=list)


@dataclass
class Report:
    title: str
    intro: str = ""
    comparisons: list[Comparison] = field(default_factory=list)
    verdicts: list[Verdict] = field(default_factory=list)
    figures: list[tuple[str, Path]] = field(default_factory=list)  # (caption, PNG)
    notes: list[str] = field(default_factory=list)
    summary: Summary | None = None


def _num(value: float | None, unit: str, c: Comparison | None = None) -> str:
    """A value of the tables; ``c``: epid's value of that comparison (to its count)."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "&ndash;"
    if c is not None:
        return c.shown(value)
    return fmt(to_display(value, unit)[0])


_CSS = """
body { font-family: system-ui, sans-serif; max-width: 76rem; margin: 1rem auto; padding: 0 1rem;
       color: #222; line-height: 1.45; }
h1 { font-size: 1.5rem; margin: 0.2rem 0; } h2 { font-size: 1.2rem; margin-top: 2rem;
     border-bottom: 1px solid #ccc; }
#summary { border: 1px solid #ccc; border-radius: 6px; padding: 0.5rem 1rem; line-height: 1.3; }
#summary h3 { font-size: 1rem; margin: 0.4rem 0 0.2rem; }
#summary .cols { display: flex; gap: 2rem; } #summary .cols > div { flex: 1; min-width: 0; }
#summary table { font-size: 0.85rem; } #summary td, #summary th { padding: 0.1rem 0.4rem; }
#summary ul { margin: 0.2rem 0; padding-left: 0; list-style: none; font-size: 0.88rem; }
#summary li { margin-bottom: 0.15rem; } #summary td:first-child { white-space: nowrap; }
p.checks { font-size: 0.88rem; margin: 0.2rem 0; }
p.verdict { font-size: 1.05rem; font-weight: 600; margin: 0.3rem 0; }
.sub { color: #555; font-size: 0.9rem; margin: 0; }
table { border-collapse: collapse; width: 100%; font-size: 0.92rem; }
th, td { text-align: left; padding: 0.25rem 0.5rem; border-bottom: 1px solid #eee;
         vertical-align: top; }
td.n { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
.pass { color: #17702a; font-weight: 600; } .fail { color: #b00020; font-weight: 600; }
.skip { color: #777; } figure { margin: 1.5rem 0; } img { max-width: 100%; border: 1px solid #ddd; }
.figs { display: grid; grid-template-columns: repeat(auto-fit, minmax(34rem, 1fr)); gap: 1rem; }
figcaption { font-size: 0.9rem; color: #555; } .src { color: #666; font-size: 0.85rem; }
td.src { overflow-wrap: anywhere; }
"""

_SCRIPT = """
<script>
window.addEventListener('load', function () {
  var imgs = document.getElementsByTagName('img'), ok = 0;
  for (var i = 0; i < imgs.length; i++) {
    if (imgs[i].complete && imgs[i].naturalWidth > 0) { ok++; }
  }
  var t = 'epid report: images ' + ok + '/' + imgs.length, s = document.getElementById('summary');
  if (s) {
    var r = s.getBoundingClientRect();
    t += '; summary ' + Math.round(r.top) + '-' + Math.round(r.bottom) + ' of ' +
         window.innerHeight + ' px, ' + Math.round(r.right) + ' of ' + window.innerWidth;
  }
  document.title = t;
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
        out.append(f"<p class='sub'>{e(report.intro)}</p>")
    if report.summary is not None:
        out += _summary(report.summary)
    out += _figures(report.figures)
    out.append("<h2>Details</h2>")
    if report.comparisons:
        out += [
            "<h3>Every number of the paper beside epid's</h3>",
            "<table><tr><th>quantity</th><th>unit</th><th>paper</th><th>epid</th>"
            "<th>difference</th><th>%</th><th>from</th></tr>",
        ]
        for c in report.comparisons:
            d_abs, d_rel = c.difference()
            _, unit = to_display(1.0, c.unit, quantity_of(c.quantity))
            note = f"<br><span class='src'>{e(c.note)}</span>" if c.note else ""
            out.append(
                f"<tr><td>{e(c.quantity)}{note}</td><td>{e(unit)}</td>"
                f"<td class='n'>{_num(c.paper, c.unit)}</td>"
                f"<td class='n'>{_num(c.epid, c.unit, c)}</td>"
                f"<td class='n'>{e(d_abs)}</td><td class='n'>{e(d_rel)}</td>"
                f"<td class='src'>{e(c.source)}</td></tr>"
            )
        out.append("</table>")
    if report.verdicts:
        out += ["<h3>Checks</h3>", "<table><tr><th>check</th><th>figure</th><th>verdict</th></tr>"]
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
    if report.notes:
        out.append("<h3>Notes</h3><ul>")
        out += [f"<li>{e(n)}</li>" for n in report.notes]
        out.append("</ul>")
    out += [_SCRIPT, "</body></html>"]
    return "\n".join(out) + "\n"


_CLASS = {True: "pass", False: "fail", None: ""}
_MARK = {True: "<span class='pass'>&#10004;</span> ", False: "<span class='fail'>&#10008;</span> ",
         None: "<span class='skip'>&#9675;</span> "}  # fmt: skip


def _summary(sm: Summary) -> list[str]:
    """The first screen: the verdict, then identified values | controllers and checks."""
    e = html.escape
    out = [
        "<section id='summary'>",
        f"<p class='verdict {_CLASS[sm.verdict.ok]}'>{e(sm.verdict.text)}</p>",
    ]
    if sm.exports:
        out += ["<ul class='exports'>"]
        out += [f"<li>{_MARK[c.ok]}{e(c.text)}</li>" for c in sm.exports]
        out += ["</ul>"]
    out += [
        "<div class='cols'><div>",
        "<h3>The rig, identified, beside the paper</h3>",
        "<table><tr><th>quantity</th><th>epid</th><th>paper</th><th>unit</th><th>%</th>"
        "<th>from</th></tr>",
    ]
    for c in sm.identified:
        _, rel = c.difference()
        _, unit = to_display(1.0, c.unit, quantity_of(c.quantity))
        out.append(
            f"<tr><td>{e(c.summary)}</td><td class='n'>{_num(c.epid, c.unit, c)}</td>"
            f"<td class='n'>{_num(c.paper, c.unit)}</td><td>{e(unit)}</td>"
            f"<td class='n'>{e(rel)}</td><td class='src'>{e(_origin(c.source))}</td></tr>"
        )
    out += ["</table></div><div>", "<h3>The controllers on the simulator (Figure 8)</h3><ul>"]
    out += [f"<li>{_MARK[c.ok]}{e(c.text)}</li>" for c in sm.controllers]
    out.append("</ul>")
    if sm.checks is not None:
        out += ["<h3>The C export's checks</h3>",
                f"<p class='checks'>{_MARK[sm.checks.ok]}{e(sm.checks.text)}</p>"]  # fmt: skip
    out.append("</div></div></section>")
    return out


def _origin(source: str) -> str:
    """A short provenance tag: the log a command identified it from, a default, or as is
    (``set in FILE``)."""
    if source.startswith("default"):
        return "default"
    if source.startswith("epid "):
        words = source.split(",")[0].split(" (")[0].split()
        logs = [w for w in words if "." in w]
        return logs[-1] if logs else " ".join(words)
    return source


def _figures(figures: list[tuple[str, Path]]) -> list[str]:
    if not figures:
        return []
    e = html.escape
    out = ["<h2>Figures</h2>", "<div class='figs'>"]
    for caption, path in figures:
        data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
        out.append(
            f"<figure><img alt='{e(caption)}' src='data:image/png;base64,{data}'>"
            f"<figcaption>{e(caption)}</figcaption></figure>"
        )
    out.append("</div>")
    return out


def write_report(report: Report, path: Path) -> Path:
    from epid.paths import write_file

    return write_file(Path(path), render(report), "the report")
