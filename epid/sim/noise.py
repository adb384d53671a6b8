"""Seeded noise that C can reproduce: a counter-based generator, Box-Muller, a biquad.

numpy's generators are not practical to re-implement in C, so the simulator draws its
noise from SplitMix64 (Steele, Lea and Flood 2014) on a counter: sample ``i`` of stream
``s`` under seed ``seed`` is a pure function of (seed, s, i). The same three lines of C
give the same bits. Normal deviates come from the Box-Muller transform of two uniforms.

Band-limited noise (the valve's pressure chatter) is white noise through a second-order
band-pass (the RBJ cookbook's constant-peak-gain biquad), normalised to unit RMS.
"""

from __future__ import annotations

import functools
import math

import numpy as np

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_STREAM = np.uint64(0xD1B54A32D192ED03)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_MASK = (1 << 64) - 1


def splitmix64(x: np.ndarray) -> np.ndarray:
    """The SplitMix64 finaliser applied elementwise to uint64 counters."""
    with np.errstate(over="ignore"):
        z = x + _GOLDEN
        z = (z ^ (z >> np.uint64(30))) * _M1
        z = (z ^ (z >> np.uint64(27))) * _M2
        return z ^ (z >> np.uint64(31))


def _counter_base(seed: int, stream: int) -> np.uint64:
    return np.uint64((seed * 0x9E3779B97F4A7C15 + stream * 0xD1B54A32D192ED03) & _MASK)


def uniform(seed: int, stream: int, start: int, n: int) -> np.ndarray:
    """``n`` uniforms in (0, 1) for counters ``start .. start+n-1`` of a stream."""
    base = _counter_base(seed, stream)
    with np.errstate(over="ignore"):
        c = base + np.arange(start, start + n, dtype=np.uint64)
    bits = splitmix64(c) >> np.uint64(11)  # 53 bits
    return (bits.astype(np.float64) + 0.5) * (1.0 / 9007199254740992.0)


def normal(seed: int, stream: int, start: int, n: int) -> np.ndarray:
    """``n`` standard normal deviates: Box-Muller on counters 2i (radius) and 2i+1 (angle)."""
    u = uniform(seed, stream, 2 * start, 2 * n)
    u1, u2 = u[0::2], u[1::2]
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * math.pi * u2)


def bandpass_coefficients(f0: float, q: float, fs: float) -> tuple[float, ...]:
    """RBJ band-pass (0 dB peak) biquad: (b0, b1, b2, a1, a2), a0 normalised to 1."""
    w0 = 2.0 * math.pi * f0 / fs
    alpha = math.sin(w0) / (2.0 * q)
    a0 = 1.0 + alpha
    return (alpha / a0, 0.0, -alpha / a0, -2.0 * math.cos(w0) / a0, (1.0 - alpha) / a0)


@functools.lru_cache(maxsize=64)
def bandpass_rms_gain(coef: tuple[float, ...]) -> float:
    """RMS of the biquad's output for unit white noise (sum of the squared impulse response).

    Remembered per ``coef`` (a pure function of it): every simulated drive asks for it, and
    its 20 000 samples in Python take 4 ms, 0.6 s of CPU over the 161 drives of ``epid
    demo``."""
    b0, b1, b2, a1, a2 = coef
    x1 = x2 = y1 = y2 = 0.0
    acc = 0.0
    for i in range(20000):
        x = 1.0 if i == 0 else 0.0
        y = b0 * x + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2
        x2, x1, y2, y1 = x1, x, y1, y
        acc += y * y
    return math.sqrt(acc)
