"""What the shipped chain shows people: one unit per quantity, short result lines (issue 22,
parts 1 and 5).

One run of ``epid demo`` in human form (not ``--json``) and every command's human table on
its logs and project; the test walks their stdout and stderr, the report's HTML and the C
READMEs, collects each quantity (a symbol such as ``theta``, ``T_p``, ``F_s``) with the unit
it is shown in, and fails on a quantity shown in two units (theta was ``0.009831 s`` in
fit-step's table and ``9.83 ms`` in its figure and in tune's warning).
"""

import re
from html import unescape
from html.parser import HTMLParser

import pytest
from typer.testing import CliRunner

from epid.cli.app import app
from epid.cli.progress import WIDTH
from epid.units import DISPLAY, QUANTITY_DISPLAY

runner = CliRunner()

#: every unit a person is shown (epid.units' display units, and those written out in prose)
UNITS = sorted(
    {u for u, _ in DISPLAY.values() if u} | {q[1] for q in QUANTITY_DISPLAY.values()}
    | {"ms", "us", "mm", "m", "cm^2", "kPa", "Pa", "mV", "N s/m", "V/count", "Hz", "MHz", "B"},
    key=len, reverse=True,
)  # fmt: skip
#: a quantity's symbol: K_p, T_1, u_lo, F_s, theta, delta, T (the sample time), A (the piston
#: area), m (the moving mass); a project key's section is dropped (plant.A is A)
SYMBOL = r"(?:[A-Za-z]{1,3}_[A-Za-z0-9]{1,6}|theta|delta|T|A|m)"
NUMBER = r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?"
UNIT = "(?:" + "|".join(re.escape(u) for u in UNITS) + ")"
# "theta = 9.83 ms", "T_1 0.1385 s", "K_R 10.45 V/V", "k_f 59.1..71.5 N s/m" (single
# spaces: a text table's columns, two spaces apart, are read by text_table_units)
INLINE = re.compile(
    rf"(?<![\w.])(?:[a-z_]+\.)*({SYMBOL})(?: ?= ?|: | )({NUMBER})(?: ?(?:/|\.\.) ?{NUMBER})? ?"
    rf"({UNIT})(?![\w/^*])"
)
# a column "theta [ms]", "K_p [MPa/V]"
COLUMN = re.compile(rf"(?<![\w.])({SYMBOL}) \[({UNIT})\]")


def _unit(u: str) -> str:
    return u.replace("*", " ")  # N*s/m and N s/m are one unit


def _symbol(label: str) -> str | None:
    word = re.split(r"[\s,(]", label.strip(), maxsplit=1)[0].rsplit(".", 1)[-1]
    return word if re.fullmatch(SYMBOL, word) else None


def text_table_units(text: str):
    """(quantity, unit) of every row of a text table with a ``unit`` column: the header's
    cells are two spaces or more apart, the rows follow (a ``---`` rule between) up to a
    blank or indented line; the unit is read under its header (left-aligned), the value
    between the label's column and the unit's (``epid params`` aligns it right)."""
    lines = text.splitlines()
    for i, head in enumerate(lines):
        cols = [(m.start(), m.group()) for m in re.finditer(r"\S+(?: \S+)*", head)]
        names = [c for _, c in cols]
        if head.startswith(" ") or "unit" not in names or names.index("unit") < 2:
            continue
        k = names.index("unit")
        start, end = cols[k][0], cols[k + 1][0] if k + 1 < len(cols) else None
        for row in lines[i + 1 :]:
            if re.fullmatch(r"-+(  -+)*", row.strip()):
                continue
            if not row.strip() or row.startswith(" "):
                break
            label = re.split(r"\s{2,}", row.strip())[0]
            value = row[len(label) : start].split()
            cell = row[start:end]  # the unit, then at least two spaces before a cell without
            unit = "" if cell.startswith(" ") else re.split(r"\s{2,}", cell)[0].strip()
            q = _symbol(label)
            if q and unit and value and re.fullmatch(NUMBER, value[0]):
                yield q, unit


class _Tables(HTMLParser):
    """The rows of every HTML table as lists of cell texts, and the page's text."""

    def __init__(self) -> None:
        super().__init__()
        self.tables, self.text, self._cell = [], [], None

    def handle_starttag(self, tag, attrs):
        if tag == "table":
            self.tables.append([])
        elif tag == "tr" and self.tables:
            self.tables[-1].append([])
        elif tag in ("td", "th"):
            self._cell = []

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None and self.tables:
            self.tables[-1][-1].append("".join(self._cell).strip())
            self._cell = None
        if tag in ("p", "li", "tr", "td", "th", "figcaption", "h2", "h3", "div"):
            self.text.append("\n")

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)
        self.text.append(data)


def grid_units(rows: list[list[str]]):
    """(quantity, unit) of the rows of a table (HTML or Markdown) under its header row: a
    ``unit`` column, or the unit written after the value (``| theta | 9.83 ms | ... |``)."""
    if not rows:
        return
    head = [h.lower() for h in rows[0]]
    for row in rows[1:]:
        if not row:
            continue
        q = _symbol(row[0])
        if q is None:
            continue
        if "unit" in head and head.index("unit") < len(row) and row[head.index("unit")]:
            yield q, row[head.index("unit")]
        for h, cell in zip(head[1:], row[1:], strict=False):
            if h not in ("value", "epid", "paper"):
                continue
            m = re.fullmatch(rf"({NUMBER})(?:\s*(?:/|\.\.)\s*{NUMBER})?\s+({UNIT})", cell)
            if m:
                yield q, m.group(2)


def markdown_tables(text: str) -> list[list[list[str]]]:
    tables, cur = [], []
    for line in text.splitlines():
        if line.startswith("|"):
            cells = [c.strip().strip("`") for c in line.strip().strip("|").split("|")]
            if not all(re.fullmatch(r"-+", c) for c in cells):
                cur.append(cells)
        elif cur:
            tables.append(cur)
            cur = []
    return tables + ([cur] if cur else [])


def units_shown(texts: dict[str, str], html: dict[str, str], markdown: dict[str, str]):
    """quantity -> {unit -> [where]} over plain text, HTML pages and Markdown files."""
    seen: dict[str, dict[str, list[str]]] = {}

    def add(q, u, where):
        seen.setdefault(q, {}).setdefault(_unit(u), []).append(where)

    def prose(text, where):
        for m in INLINE.finditer(text):
            add(m.group(1), m.group(3), f"{where}: {m.group(0)!r}")
        for m in COLUMN.finditer(text):
            add(m.group(1), m.group(2), f"{where}: {m.group(0)!r}")

    for where, text in texts.items():
        prose(text, where)
        for q, u in text_table_units(text):
            add(q, u, f"{where}: table row {q}")
    for where, page in html.items():
        p = _Tables()
        p.feed(page)
        prose(unescape("".join(p.text)), where)
        for t in p.tables:
            for q, u in grid_units(t):
                add(q, u, f"{where}: table row {q}")
    for where, text in markdown.items():
        prose(re.sub(r"^\|.*$", "", text, flags=re.M), where)  # tables below
        for t in markdown_tables(text):
            for q, u in grid_units(t):
                add(q, u, f"{where}: table row {q}")
    return seen


def two_units(seen):
    return {q: us for q, us in seen.items() if len(us) > 1}


# ----------------------------------------------------------------------------- the walker


def test_the_walker_finds_a_quantity_in_two_units():
    """The test below can fail: theta in s in a table and in ms in a figure's text, T_p in
    s in a Markdown table and in ms in HTML."""
    table = ("quantity  value     unit\n--------  --------  ----\n"
             "theta     0.009831  s\nT_p       0.15      s\n")  # fmt: skip
    seen = units_shown(
        {"fit-step": table, "tune": "warning: dead time theta = 9.83 ms, T_1 0.1385 s"},
        {"report": "<table><tr><th>quantity</th><th>value</th></tr>"
                   "<tr><td>T_p (pressure lag)</td><td>150.1 ms</td></tr></table>"},
        {"README": "| quantity | value |\n|---|---|\n| k_f | 64.99 N s/m |\n"},
    )  # fmt: skip
    assert set(two_units(seen)) == {"theta", "T_p"}
    assert set(seen["theta"]) == {"s", "ms"} and set(seen["T_1"]) == {"s"}
    assert set(seen["k_f"]) == {"N s/m"}


# ----------------------------------------------------------------------- the shipped chain


COMMANDS = {
    "calibrate": ["calibrate", "{logs}/calibration.csv"],
    "hysteresis": ["hysteresis", "{logs}/sweep.csv"],
    "fit-step": ["fit-step", "{logs}/step.csv"],
    "breakaway": ["breakaway", "{logs}/ramp.csv"],
    "breakaway --loaded": ["breakaway", "{logs}/ramp_loaded.csv", "--loaded"],
    "friction": ["friction", "{logs}/friction.csv"],
    "tune": ["tune"],
    "tune --loaded": ["tune", "--loaded"],
    "params": ["params"],
    "compare": ["compare", "--law", "adaptive,paper", "--duration", "2"],
    "simulate step": ["simulate", "step", "--out", "{logs}/../sim-step.csv"],
    "simulate square": ["simulate", "square", "--duration", "4", "--out", "{logs}/../sq.csv"],
}


@pytest.fixture(scope="module")
def shipped(tmp_path_factory):
    """The demo's stdout and stderr (human form), each command's on its logs and project,
    the report and the C READMEs."""
    out = tmp_path_factory.mktemp("units") / "demo"
    r = runner.invoke(app, ["demo", "--out", str(out), "--no-pil"], env={"NO_COLOR": "1"})
    assert r.exit_code == 0, r.output
    texts = {"demo (stdout)": r.stdout, "demo (stderr)": r.stderr}
    proj = str(out / "epid.toml")
    for name, args in COMMANDS.items():
        args = [a.format(logs=out / "logs") for a in args]
        c = runner.invoke(app, [*args, "--project", proj], env={"NO_COLOR": "1"})
        assert c.exit_code == 0, (name, c.output)
        texts[f"epid {name} (stdout)"] = c.stdout
        texts[f"epid {name} (stderr)"] = c.stderr
    html = {"report.html": (out / "report.html").read_text()}
    md = {f"{p.parent.name}/README.md": p.read_text() for p in sorted(out.glob("c-*/README.md"))}
    assert len(md) == 4
    return texts, html, md


def test_every_quantity_is_shown_in_one_unit(shipped):
    seen = units_shown(*shipped)
    # the walker found the quantities of every output (not a vacuous pass)
    for q in ("theta", "T_p", "K_p", "F_s", "F_c", "u_co", "K_R", "T_1", "T_D", "k_f"):
        assert q in seen, q
    assert set(seen["theta"]) == {"ms"}
    bad = {q: {u: w[:3] for u, w in us.items()} for q, us in two_units(seen).items()}
    assert not bad, bad


def test_the_chain_s_progress_lines_are_short(shipped):
    """Each stage's and check's line on stderr: at most about 100 characters (the details
    are in --json and under -v); the warnings are sentences, not result lines."""
    texts, _, _ = shipped
    lines = [x for x in texts["demo (stderr)"].splitlines() if not x.startswith("epid: ")]
    assert sum(1 for x in lines if re.match(r"\s+(done|failed|c-\S+/ in) ", x)) >= 17
    long = [x for x in lines if len(x) > WIDTH]
    assert not long, long


def test_measured_positions_are_shown_to_the_count(shipped):
    """A position read through the ADC (one count 0.244 mm) has 2 decimals in mm: the demo's
    Figure 8 rows and simulate square's (were 7.4219 mm and 0.5859 mm)."""
    texts, html, _ = shipped
    rows = [
        line
        for name in ("demo (stdout)", "epid simulate square (stdout)")
        for line in texts[name].splitlines()
        if re.match(r"(max overshoot|max \|steady-state error\||step \d .*overshoot)", line)
    ]
    assert len(rows) >= 8 + 2
    for line in rows:
        value = re.search(r"\s(\d+\.\d+)\s+mm", line)
        assert value and re.fullmatch(r"\d+\.\d\d", value.group(1)), line
    cells = re.findall(
        r"Figure 8 \([^)]*\)(?:<br>.*?)?</td><td>mm</td><td class='n'>[^<]*</td>"
        r"<td class='n'>([^<]*)</td>",
        html["report.html"],
    )
    assert len(cells) == 8 and all(re.fullmatch(r"\d+\.\d\d", c) for c in cells), cells
