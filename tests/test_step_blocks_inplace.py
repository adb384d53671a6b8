"""identify/step: the block means written in place (``x_blocks(out=...)``, the rows of
``Design.X_blocks``) are the same doubles as before, bit for bit (the expected: the
function without ``out``, then copied into a matrix, as X_blocks did)."""

from __future__ import annotations

import numpy as np
import pytest

from epid.identify.step import response as resp
from epid.identify.step.design import Design


def _blocks(rng, n_blocks: int, n_jumps: int):
    m = rng.integers(1, 40, n_blocks).astype(float)
    a = np.concatenate([[0.0], np.cumsum(m)[:-1]])
    sig = np.sort(rng.uniform(-3, a[-1] + 5, n_jumps))
    dv = rng.standard_normal(n_jumps)
    return a, m, sig, dv


@pytest.mark.parametrize("n_jumps", [0, 1, 5, resp._FILL_RUNS - 1, resp._FILL_RUNS + 7, 500])
def test_x_blocks_in_place_is_bit_for_bit_the_same(n_jumps):
    rng = np.random.default_rng(n_jumps)
    a, m, sig, dv = _blocks(rng, 3000, n_jumps)
    for hT in (1e-3, 0.05, 2.0):
        want = resp.x_blocks(a, m, sig, dv, hT)
        out = np.full((2, a.size), np.nan)
        got = resp.x_blocks(a, m, sig, dv, hT, out=out[1])
        assert got is not None and np.shares_memory(got, out)
        assert np.array_equal(out[1].view(np.int64), want.view(np.int64))
        assert np.isnan(out[0]).all()  # the other row untouched


def test_design_x_blocks_rows_are_the_former_matrix():
    rng = np.random.default_rng(7)
    a, m, _, _ = _blocks(rng, 2000, 0)
    n = int(a[-1] + m[-1])
    ev = np.sort(rng.choice(n, 12, replace=False))  # the change instants, in samples
    jumps = [rng.standard_normal(ev.size) for _ in range(4)]
    design = Design(np.arange(n) * 1e-3, ev, jumps, list("abcd"), 1e-3, True)
    for T, th in ((0.15, 0.02), (0.01, 0.0)):
        X = design.X_blocks(a, m, T, th)
        s = ev + th / design.h
        want = np.array([resp.x_blocks(a, m, s, dv, design.h / T) for dv in design.jumps])
        assert X.shape == want.shape and X.flags.c_contiguous
        assert np.array_equal(X.view(np.int64), want.view(np.int64))
