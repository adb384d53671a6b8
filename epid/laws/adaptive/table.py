"""The adaptive law's learned jump table: the jump J(u) [m] a knob u moves the drive, read
linear between the knots of :data:`~epid.laws.adaptive.params.KNOTS`, the knob for a
distance, and the learning from each jump (:meth:`JumpTable._learn`). A mixin of
:class:`epid.laws.adaptive.law.AdaptiveController`, whose state (``self.p``, the table's
codes, the seen marks) it reads; the C's ``jump``, ``knob_for`` and ``learn`` do the same
float32 operations in the same order (law.py's docstring)."""

from __future__ import annotations

import numpy as np

from epid.laws.adaptive.params import (
    decode_units,
    encode_jump,
)

f32 = np.float32

__all__ = ["JumpTable"]


class JumpTable:
    """The jump table's reads and its learning (a mixin: see the module docstring)."""

    def _jk(self, i: int) -> np.float32:
        return f32(decode_units(self.table[i])) * self.k["J_unit"]

    def _pk(self, i: int) -> np.float32:
        return f32(decode_units(self.k["prior_code"][i])) * self.k["J_unit"]

    def _segment(self, u: np.float32) -> tuple[int, np.float32]:
        """The segment of the knots that holds u (the last one beyond), u's place in it."""
        kn = self.k["knots"]
        i = 0
        while i < self.nk - 2 and kn[i + 1] < u:
            i += 1
        return i, (u - kn[i]) / (kn[i + 1] - kn[i])

    def _J(self, u: np.float32) -> np.float32:
        """The table's jump [m] at knob u (linear between knots)."""
        i, w = self._segment(u)
        j0 = self._jk(i)
        return j0 + (self._jk(i + 1) - j0) * w

    def _seen(self, u: np.float32) -> bool:
        i, w = self._segment(u)
        return bool(self.seen >> (i if w < f32(0.5) else i + 1) & 1)

    def _u_for(self, d: np.float32, limit: np.float32, late: bool) -> np.float32:
        """The knob whose jump is d [m]; at a cliff the lower end, or the upper one where
        its jump stays within ``limit``. ``late``: where the lower end was seen to move
        less than a count, the upper one if it lands nearer than ``give_f`` of the
        distance now, else -1 (no jump is worth making)."""
        k = self.k
        kn = k["knots"]
        n = self.nk
        if d >= self._jk(n - 1):
            return kn[n - 1]
        i = 0
        while self._jk(i + 1) < d:
            i += 1
        j0, j1 = self._jk(i), self._jk(i + 1)
        if j1 - j0 > k["cliff"]:
            if j1 <= limit:
                return kn[i + 1]
            if late and j0 < k["count"] and self.seen >> i & 1:
                ae = limit - k["allow"]
                near = abs(j1 - ae) < k["give_f"] * ae and j1 <= limit + k["allow"]
                return kn[i + 1] if near else f32(-1.0)
            return kn[i]
        if j1 - j0 <= f32(0.0):
            return kn[i]
        return kn[i] + (kn[i + 1] - kn[i]) * ((d - j0) / (j1 - j0))

    def _learn(self, u: np.float32, jo: np.float32) -> None:
        """The knots around u move toward the observed jump jo [m] and the nearer is
        marked seen; the unseen knots on either side, up to the next seen one, take its
        ratio to the prior (within 1/g_max .. g_max, none where the seen knot's jump and
        its prior are both below a count, and no further than that seen knot's jump); the
        table stays non-decreasing."""
        k = self.k
        n = self.nk
        i, w = self._segment(u)
        if w > f32(1.0):
            w = f32(1.0)
        j0 = self._jk(i)
        jp = j0 + (self._jk(i + 1) - j0) * w
        err = jo - jp
        eta = k["eta"] if (jo > k["small"] or jp > k["small"]) else k["eta_small"]
        self.table[i] = encode_jump(j0 + eta * err * (f32(1.0) - w))
        self.table[i + 1] = encode_jump(self._jk(i + 1) + eta * err * w)
        b = i if w < f32(0.5) else i + 1
        self.seen |= 1 << b
        f = k["J_floor"]
        g = (self._jk(b) + f) / (self._pk(b) + f)
        if self._jk(b) < k["count"] and self._pk(b) < k["count"]:
            g = f32(1.0)  # both below a count: jumps seen in whole counts give no ratio
        if g > k["g_max"]:  # a prior of about 0 (the twin put a cliff elsewhere)
            g = k["g_max"]  # has no ratio worth carrying
        if g < k["g_min"]:
            g = k["g_min"]
        for step, end in ((1, n), (-1, -1)):
            e = b + step  # the next seen knot this way (or the end)
            while e != end and not (self.seen >> e & 1):
                e += step
            j = b + step
            while j != e:  # carried no further than the seen knot's own jump
                c = encode_jump((self._pk(j) + f) * g - f)
                if e != end and ((c > self.table[e]) if step > 0 else (c < self.table[e])):
                    c = self.table[e]  # codes order as their jumps do
                self.table[j] = c
                j += step
        for j in range(i + 1, n):  # non-decreasing: what rose lifts those above,
            if self.table[j] < self.table[j - 1]:
                self.table[j] = self.table[j - 1]
        for j in range(i, -1, -1):  # what fell lowers those below
            if self.table[j] > self.table[j + 1]:
                self.table[j] = self.table[j + 1]

    # ------------------------------------------------------------------ braking
