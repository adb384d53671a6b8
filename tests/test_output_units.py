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
from pathlib import Path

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


def figure_texts(fig) -> list[str]:
    """Every text matplotlib writes into ``fig``: the titles, axis labels, annotations,
    legends (tests/figures.py's ``labelled_texts``) and the tick labels, once drawn."""
    from tests.figures import labelled_texts

    fig.canvas.draw()
    texts = [t.get_text() for _, t in labelled_texts(fig)]
    texts += [leg_t.get_text() for leg in fig.legends for leg_t in leg.get_texts()]
    for ax in fig.axes:
        for t in [*ax.get_xticklabels(), *ax.get_yticklabels()]:
            if t.get_visible() and t.get_text():
                texts.append(t.get_text())
    return [t.replace("\u2212", "-") for t in texts if t.strip()]  # matplotlib's minus


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    """One ``epid demo`` (human form, no PIL): its folder, its output and the texts of
    every figure it wrote (collected as each is saved: Figure.savefig, Agg)."""
    from matplotlib.figure import Figure

    out = tmp_path_factory.mktemp("units") / "demo"
    figures: dict[str, list[str]] = {}
    savefig = Figure.savefig

    def collect(fig, fname, *args, **kwargs):
        name = Path(str(fname)).name.split(".png")[0].lstrip(".")  # a temporary beside it
        figures[name] = figure_texts(fig)
        return savefig(fig, fname, *args, **kwargs)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(Figure, "savefig", collect)
        r = runner.invoke(app, ["demo", "--out", str(out), "--no-pil"], env={"NO_COLOR": "1"})
    assert r.exit_code == 0, r.output
    return out, r, figures


@pytest.fixture(scope="module")
def shipped(demo_run):
    """The demo's stdout and stderr (human form), each command's on its logs and project,
    the texts of the demo's figures, the report and the C READMEs."""
    out, r, figures = demo_run
    texts = {"demo (stdout)": r.stdout, "demo (stderr)": r.stderr}
    texts.update({f"figure {n}": "\n".join(ts) for n, ts in figures.items()})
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
        if re.match(
            r"(max overshoot|max \|(steady-state error|error at rest)\||step \d .*overshoot)", line
        )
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


# ------------------------------------------------------------ result lines (issue 22, 1)


def test_every_result_line_of_the_demo_is_short(shipped):
    """Every line the demo prints on stdout (the verdict, each controller, the table of the
    paper's numbers, the C checks' tally; ``epid run`` renders the same): at most WIDTH
    characters. The demo's verdict lines were 107-129 characters, its tally 214 and its
    table 108; the details are in --json and under -v."""
    texts, _, _ = shipped
    lines = texts["demo (stdout)"].splitlines()
    assert lines[0].startswith("verdict: ") and any(x.startswith("C checks, 4 exports: ")
                                                    for x in lines)  # fmt: skip
    assert len(lines) >= 30  # the table too
    long = [x for x in lines if len(x) > WIDTH]
    assert not long, long


def _verdict_of(checks_json: Path):
    """The Verdict an export's checks.json records (the real checks' figures)."""
    import json

    from epid.codegen.verdict import Check, Verdict

    d = json.loads(checks_json.read_text())["check"]
    checks = [
        Check(name, {"pass": True, "FAIL": False}.get(c["status"]), c["figure"],
              {k: v for k, v in c.items() if k not in ("status", "figure")})
        for name, c in d["checks"].items()
    ]  # fmt: skip
    return Verdict(d["case"], checks)


def test_export_c_check_lines_are_short_and_counted(demo_run, tmp_path, monkeypatch):
    """``epid export-c --check``'s lines (each check's as it finishes, the checks' table,
    the tally) at most WIDTH characters, on the demo's own checks (its checks.json: the
    checks themselves take 20-60 s and run in tests/test_check.py); and the progress
    bar's count, check_count(law), is the count of checks each export made."""
    from epid.codegen import check as chk
    from epid.laws.registry import get as get_law

    out, _, _ = demo_run
    for case in ("unloaded", "loaded", "unloaded-paper", "loaded-paper"):
        law = case.partition("-")[2] or "combined"
        assert len(_verdict_of(out / f"c-{case}" / "checks.json").checks) == chk.check_count(
            get_law(law)
        ), case
    real = _verdict_of(out / "c-unloaded-paper" / "checks.json")  # a failure among them

    def run_checks(files, project, traj, params, prefix, case, pil=True, progress=None,
                   law=None):  # fmt: skip
        for c in real.checks:
            progress(c, 2.5)
        return real

    monkeypatch.setattr(chk, "run_checks", run_checks)
    monkeypatch.chdir(tmp_path)
    r = runner.invoke(app, ["export-c", "--check", "--law", "paper", "--out", "c",
                            "--project", str(out / "epid.toml")],
                      env={"NO_COLOR": "1", "EPID_NO_PROGRESS": "1"})  # fmt: skip
    assert r.exit_code == 1, r.output  # the paper's law fails its accuracy
    err = [x for x in r.stderr.splitlines() if not x.startswith("epid: ")]
    assert sum(1 for x in err if re.match(r"\s+\d+\.\d s  (pass|FAIL|not run) ", x)) == 13
    assert any(x.startswith("accuracy  ") and "FAIL" in x for x in r.stdout.splitlines())
    long = [x for x in r.stdout.splitlines() + err if len(x) > WIDTH]
    assert not long, long


# ------------------------------------------------------- the figures' own numbers (part 5)

#: the demo's figures (tests/test_plots.py checks what each draws)
FIGURES = {
    "calibration", "sweep", "step", "ramp", "ramp_loaded", "friction", "tune_unloaded",
    "tune_loaded", "compare", "square_combined_unloaded", "square_combined_loaded",
    "square_paper_unloaded", "square_paper_loaded",
}  # fmt: skip


def significant_digits(number: str) -> int:
    """Significant digits as written: ``0.04312`` 4, ``598.3`` 4, ``250`` 2, ``1e-05`` 1."""
    mantissa = re.split(r"[eE]", number.lstrip("+-"))[0]
    digits = mantissa.replace(".", "").lstrip("0")
    if "." not in mantissa:
        digits = digits.rstrip("0")
    return max(len(digits), 1)


def too_many_digits(texts: dict[str, str]) -> list[str]:
    """Numbers of more than 4 significant digits in ``texts`` (name -> text); R^2 is shown
    to 6 decimals as in epid calibrate's table (0.999999: its distance from 1 is the
    figure)."""
    bad = []
    for where, text in texts.items():
        for m in re.finditer(rf"(?<![\w.^]){NUMBER}(?![\w.])", text):
            before = text[max(0, m.start() - 6) : m.start()]
            if significant_digits(m.group()) > 4 and "R^2 =" not in before:
                bad.append(
                    f"{where}: {m.group()!r} in {text[max(0, m.start() - 30) : m.end() + 10]!r}"
                )
    return bad


def test_the_digit_counter_and_the_figure_walker_can_fail():
    assert [significant_digits(x) for x in ("0.04312", "598.3", "250", "1e-05", "-35.23")] == [
        4, 4, 2, 1, 4]  # fmt: skip
    bad = too_many_digits({"f": "theta = 9.8307 ms, T_1 0.1385 s, R^2 = 0.999998"})
    assert len(bad) == 1 and bad[0].startswith("f: '9.8307' in ")
    # a figure's theta in s beside the table's ms: two units (the walker of the texts)
    seen = units_shown({"figure step": "theta = 0.009831 s", "table": "theta = 9.831 ms"}, {}, {})
    assert set(two_units(seen)) == {"theta"}


def test_every_figure_of_the_demo_shows_one_unit_and_four_digits(demo_run, shipped):
    """The texts of every figure the demo writes (titles, legends, annotations, tick
    labels; matplotlib's Figure objects, Agg): no number with more than 4 significant
    digits, and each quantity in the unit of the tables (the walk of
    test_every_quantity_is_shown_in_one_unit covers them with the text outputs; here:
    that it found the figures' quantities). Before issue 22's part 5 the figures showed
    theta 9.83 ms (tables 9.831), F_s 35.2 N (35.23), k_f 65 N s/m (64.99), u_lo-u_hi
    1.10-3.18 V (1.096, 3.179), the ADC count 0.244 mm (0.2441)."""
    _, _, figures = demo_run
    assert set(figures) == FIGURES, set(figures) ^ FIGURES
    texts = {f"figure {n}": "\n".join(ts) for n, ts in figures.items()}
    bad = too_many_digits(texts)
    assert not bad, bad
    seen = units_shown(texts, {}, {})
    for q in ("theta", "T_p", "K_p", "F_s", "F_c", "u_co", "K_R", "T_1", "T_D", "k_f", "v_s"):
        assert q in seen, q  # the figures show them
    assert set(seen["theta"]) == {"ms"} and set(seen["k_f"]) == {"N s/m"}  # N*s/m, as the tables
    # and the figure's value is the table's (fit-step's table shows theta at the precision
    # of its 95 % interval, fmt_interval: 9.83 beside the figure's 9.831)
    table = re.search(r"theta\s+(\d+)\.(\d+)\s+ms", shipped[0]["epid fit-step (stdout)"])
    shown = re.search(r"theta = (\d+\.\d+) ms", texts["figure step"])
    assert table and shown
    half = 0.5 * 10 ** -len(table.group(2))
    assert abs(float(shown.group(1)) - float(f"{table.group(1)}.{table.group(2)}")) <= half
