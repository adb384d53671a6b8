"""epid.identify.step.order: numpy's np.unique and np.median exactly, without numpy.ma.

The oracle is numpy itself, on arrays of every small size (odd and even counts, ties,
NaN, integers, lists, 2-D input)."""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest

from epid.identify.step.order import distinct, median


def _arrays():
    rng = np.random.default_rng(11)
    for n in range(0, 41):
        yield rng.standard_normal(n)
        yield rng.integers(-3, 4, n).astype(float)  # many ties
        yield rng.integers(-3, 4, n)  # integers
    yield [3.0, 1.0, 2.0]
    yield np.array([[4.0, 1.0], [1.0, 3.0]])
    yield np.array([0.0, -0.0, 1.0])
    yield np.array([1e308, -1e308, np.inf, -np.inf, 5e-324])


@pytest.mark.parametrize("k", range(127))
def test_median_is_numpys(k):
    a = list(_arrays())[k]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # numpy's empty-slice warning
        want = float(np.median(a))
    got = median(a)
    assert (np.isnan(want) and np.isnan(got)) or got == want, (a, got, want)
    assert type(got) is float


def test_median_of_values_with_a_nan_is_nan_as_numpys():
    rng = np.random.default_rng(3)
    for n in range(1, 30):
        a = rng.standard_normal(n)
        a[rng.integers(0, n)] = np.nan
        assert np.isnan(median(a)) and np.isnan(np.median(a))


@pytest.mark.parametrize("k", range(127))
def test_distinct_is_numpys_unique(k):
    a = list(_arrays())[k]
    want = np.unique(a)
    got = distinct(a)
    assert got.dtype == want.dtype and np.array_equal(got, want)


def test_a_fit_step_run_leaves_numpy_ma_unimported():
    """issue 11, speed: np.median and np.unique import numpy.ma on first use (10 ms)."""
    code = (
        "import sys\nimport numpy as np\nfrom epid.identify.step import fit_step, step_model\n"
        "t = np.arange(0, 8.0, 0.001)\nu = np.where(t >= 1, 2.5, 1.5) + np.where(t >= 4, 0.5, 0)\n"
        "y = step_model(t, u, 0.15, 0.22, 0.02, 0.08)\n"
        "y += 1e-3 * np.random.default_rng(0).standard_normal(t.size)\n"
        "fit_step(t, u, y, plateaus=True)\nprint('numpy.ma' in sys.modules)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.split()[-1] == "False"
