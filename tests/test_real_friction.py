"""Real public friction logs (tests/data/real, README-friction.md there): epid's values
beside the published ones.

Delft piston friction, 4 bar (EvaZillen/3D-printed-pneumatic-actuator, CC0-1.0): the
authors' analysis ("Results - Friction force.ipynb", commit 8c47ae3) takes the friction
force FF = Force(N) - Pressure(bar) * 1e5 * pi (12.5 mm)^2 after dropping the first 15
rows, and publishes FrictionFrom = mean(FF > mean FF), FrictionTo = mean(FF < mean FF) and
FrictionRange = From - To per log: 11.73 N, -2.23 N and 13.96 N on this one.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from numpy.testing import assert_allclose
from typer.testing import CliRunner

from epid.cli.app import app

REAL = Path(__file__).resolve().parent / "data" / "real"
DELFT = REAL / "delft_piston_friction_4bar.tsv"
FROM, TO, RANGE = 11.73, -2.23, 13.96  # N, the authors' values (module docstring)
ARGS = ["--col", "t=0", "--col", "x=4", "--col", "p_B=5", "--col", "F=6", "--unit", "t=ms",
        "--unit", "x=mm", "--unit", "p_B=bar", "--area", f"{math.pi * 0.0125**2:.6e}"]  # fmt: skip
runner = CliRunner()


def test_the_file_gives_the_published_numbers_by_the_authors_method():
    # the authors' formula re-applied to the committed file (provenance check)
    data = np.loadtxt(DELFT)[15:]
    FF = data[:, 6] - data[:, 5] * 1e5 * math.pi * 0.0125**2
    above, below = FF[FF > FF.mean()].mean(), FF[FF < FF.mean()].mean()
    assert_allclose([above, below, above - below], [FROM, TO, RANGE], atol=0.005)


def test_delft_friction_by_direction_against_the_published_values():
    # epid fits constant-speed stretches only (the authors average every sample on either
    # side of the mean, turnarounds included), so: +x within 5 % (11.47 N, -2.2 %), the
    # range within 7 % (13.26 N, -5.0 %), -x within 25 % (1.79 N against 2.23 N: that stroke's
    # friction grows from 0.4 to 4.5 N along it and its faster end is not a constant-speed
    # stretch)
    r = runner.invoke(app, ["friction", str(DELFT), *ARGS, "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    pos, neg = d["by_direction"]["pos"]["F_c"], d["by_direction"]["neg"]["F_c"]
    assert_allclose(pos, FROM, rtol=0.05)
    assert_allclose(neg, -TO, rtol=0.25)
    assert_allclose(pos + neg, RANGE, rtol=0.07)
    lo, hi = d["by_direction"]["pos"]["ci"]["F_c"]
    assert lo <= FROM <= hi  # the published +x value lies inside epid's interval
    a = d["asymmetry"]["F_c"]
    assert a["ci"][0] > 4.0  # strongly asymmetric: (11.47 - 1.79) / 2 = 4.84 N
    assert d["model"] == "coulomb" and "do not span" in r.stderr  # one speed each way
