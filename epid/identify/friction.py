r"""The Stribeck friction curve (Eq. 2) from constant-velocity moves, by direction.

Model (Eq. 2 of the paper, with the viscous term written with ``|v|`` so that it is odd
like the rest), with the forces of each direction ``d = sgn(v)`` of their own::

    F_f(v) = [F_c,d + (F_s,d - F_c,d) exp(-|v / v_s,d|^delta) + k_f |v|] sgn(v)

Data
----
A log in which the slider is moved at constant speeds, both ways (the simulator's
``friction`` experiment: an external drive pushes through a load cell). The force
balance of Eq. 1 with the drive's force ``F`` (+ towards +x) is
``m a = F + A (p_A - p_B) - F_f``, so on a stretch of constant velocity (``a = 0``)::

    F_f = F + A (p_A - p_B)

:func:`~epid.identify.segments.find_segments` finds those stretches from the position
alone and gives each one's speed and mean friction.

Fit
---
:func:`fit_stribeck` fits the parameters to the segments' (v, F_f) by least squares:
bounded nonlinear (``scipy.optimize.least_squares``, started from a small grid of Stribeck
speeds and exponents) for the full curve, linear for the reduced models. The 95 %
intervals come from the Jacobian at the optimum, ``cov = s^2 (J^T J)^-1`` with Student's t
on n - p degrees of freedom.

By direction (the default when both directions are logged): F_c, and F_s and v_s where
the speeds span the Stribeck region each way, are fitted for +x and -x separately (k_f and
delta are shared). The result gives the mean of both directions (``F_c``, ...) and the
asymmetry ``(value(+x) - value(-x)) / 2`` with its interval (a linear transform of the
covariance), so a drive whose friction differs by direction gets intervals that cover
each direction's friction instead of one level that fits neither.

A constant force offset ``bias`` (a force-sensor or pressure zero error) shifts both
directions' friction the same way: +bias on the +x moves and -bias (in magnitude) on the
-x moves, exactly as an asymmetry of F_c does. The two cannot be told apart from the data.
``bias=True`` fits the offset and a symmetric F_c (a sensor with a zero error);
the default fits F_c by direction (a sensor without one).

The velocity dependence is only identifiable when the speeds span the Stribeck region:
at least three distinct speed levels each way, and the lowest well below the highest.
With fewer, the fit falls back to Coulomb + viscous (two speed levels or more) or to
Coulomb alone (one), says so with an :class:`~epid.errors.EpidWarning` and leaves the
parameters it could not identify as None.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from epid.errors import DataError, EpidWarning, FitError
from epid.identify.segments import Segment, find_segments

__all__ = [
    "NAMES",
    "UNITS",
    "Segment",
    "StribeckFit",
    "find_segments",
    "fit_stribeck",
    "friction_from_log",
    "stribeck",
]

NAMES = ("F_c", "F_s", "v_s", "delta", "k_f")
UNITS = {"F_c": "N", "F_s": "N", "v_s": "m/s", "delta": "1", "k_f": "N*s/m", "bias": "N"}
SIDED = ("F_c", "F_s", "v_s")  # the parameters that may differ by direction


def stribeck(v: np.ndarray, F_c: float, F_s: float, v_s: float, delta: float, k_f: float):
    """Eq. 2: the friction force [N] at velocity ``v`` [m/s] (0 at v = 0).

    Parameters
    ----------
    v : numpy.ndarray, m/s
        Velocities (anything array-like).
    F_c : float, N
        Coulomb friction.
    F_s : float, N
        Breakaway (static) friction.
    v_s : float, m/s
        Stribeck speed.
    delta : float, 1
        Stribeck exponent.
    k_f : float, N*s/m
        Viscous coefficient.

    Returns
    -------
    numpy.ndarray, N
        ``sign(v) (F_c + (F_s - F_c) exp(-(|v| / v_s)^delta) + k_f |v|)``, the shape of ``v``.
    """
    v = np.asarray(v, dtype=float)
    av = np.abs(v)
    return np.sign(v) * (F_c + (F_s - F_c) * np.exp(-((av / v_s) ** delta)) + k_f * av)


@dataclass(frozen=True)
class StribeckFit:
    """Result of :func:`fit_stribeck` (SI). Parameters not identified are None.

    F_c, F_s : float, N; v_s : float, m/s; delta : float, 1; k_f : float, N*s/m
        The values (the mean of both directions when fitted by direction).
    ci : dict name -> (lo, hi), the 95 % intervals
    bias : float or None, N      fitted constant force offset (None when not fitted)
    rms : float, N               root mean square residual over the segments
    model : str                  "stribeck", "coulomb+viscous" or "coulomb"
    segments : tuple of Segment  the data fitted
    asym : dict name -> float, N or m/s   (value(+x) - value(-x)) / 2 of the parameters
                                 fitted by direction (empty when symmetric)
    asym_ci : dict name -> (lo, hi)       their 95 % intervals
    side_ci : dict "name+" / "name-" -> (lo, hi)  each direction's 95 % interval
    """

    F_c: float
    F_s: float | None
    v_s: float | None
    delta: float | None
    k_f: float | None
    ci: dict
    bias: float | None
    rms: float
    model: str
    segments: tuple[Segment, ...]
    asym: dict = field(default_factory=dict)
    asym_ci: dict = field(default_factory=dict)
    side_ci: dict = field(default_factory=dict)

    @property
    def by_direction(self) -> bool:
        return bool(self.asym)

    def value(self, name: str) -> float | None:
        return getattr(self, name)

    def side(self, name: str, direction: int) -> float | None:
        """``name`` towards +x (direction +1) or -x (-1): mean +- asymmetry."""
        val = self.value(name)
        if val is None:
            return None
        return val + direction * self.asym.get(name, 0.0)

    def significant(self, name: str) -> bool:
        """Does the asymmetry's 95 % interval exclude zero?"""
        lo, hi = self.asym_ci.get(name, (0.0, 0.0))
        return lo > 0 or hi < 0

    def curve(self, v: np.ndarray) -> np.ndarray:
        """The fitted friction force [N] at ``v`` [m/s] (each direction's, bias included)."""
        v = np.asarray(v, dtype=float)
        out = np.zeros_like(v)
        for d in (1, -1):
            m = np.sign(v) == d
            F_c = self.side("F_c", d)
            F_s = self.side("F_s", d) if self.F_s is not None else F_c
            v_s = self.side("v_s", d) if self.v_s is not None else 1.0
            delta = self.delta if self.delta is not None else 1.0
            k_f = self.k_f if self.k_f is not None else 0.0
            out[m] = stribeck(v[m], F_c, F_s, v_s, delta, k_f)
        return out + (self.bias or 0.0)

    def to_dict(self) -> dict:
        d: dict = {k: getattr(self, k) for k in NAMES}
        d["bias"] = self.bias
        d["ci"] = {k: list(v) for k, v in self.ci.items()}
        d["rms"] = self.rms
        d["model"] = self.model
        d["asymmetry"] = {
            k: {"value": self.asym[k], "ci": list(self.asym_ci[k])} for k in self.asym
        }
        d["by_direction"] = {
            key: {k: self.side(k, s) for k in SIDED} for key, s in (("pos", 1), ("neg", -1))
        }
        for key, sign in (("pos", "+"), ("neg", "-")):
            d["by_direction"][key]["ci"] = {
                k: list(v) for k, v in ((k, self.side_ci.get(f"{k}{sign}")) for k in SIDED) if v
            }
        d["segments"] = [
            {"v": s.v, "F_f": s.F_f, "F_std": s.F_std, "t0": s.t0, "t1": s.t1, "n": s.n}
            for s in self.segments
        ]
        return d

    def units(self) -> dict[str, str]:
        u = dict(UNITS)
        u.update({f"ci.{k}": UNITS[k] for k in self.ci})
        for k in SIDED:
            u[f"asymmetry.{k}.value"] = u[f"asymmetry.{k}.ci"] = UNITS[k]
            for side in ("pos", "neg"):
                u[f"by_direction.{side}.{k}"] = u[f"by_direction.{side}.ci.{k}"] = UNITS[k]
        u.update(
            {
                "rms": "N",
                "segments.v": "m/s",
                "segments.F_f": "N",
                "segments.F_std": "N",
                "segments.t0": "s",
                "segments.t1": "s",
                "segments.n": "1",
            }
        )
        return u


# --------------------------------------------------------------------------------- fit


def _levels(speeds: np.ndarray, ratio: float = 1.3) -> int:
    """Number of distinct speed levels (clusters wider apart than ``ratio``)."""
    s = np.sort(np.abs(speeds))
    if len(s) == 0:
        return 0
    return 1 + int(np.count_nonzero(s[1:] > ratio * s[:-1]))


def _choose_model(v: np.ndarray, n_extra: int, sides: int) -> str:
    pos, neg = v > 0, v < 0
    levels = min(_levels(v[pos]), _levels(v[neg])) if pos.any() and neg.any() else _levels(v)
    av = np.abs(v)
    spread = float(av.max() / av.min())
    n = len(v)
    if levels >= 3 and spread >= 5.0 and n >= 2 + 3 * sides + n_extra + 1:
        model = "stribeck"
    elif levels >= 2 and n >= 1 + sides + n_extra + 1:
        model = "coulomb+viscous"
    else:
        model = "coulomb"
    if model != "stribeck":
        warnings.warn(
            f"the speeds ({av.min() * 1e3:.3g} .. {av.max() * 1e3:.3g} mm/s, {levels} level(s) "
            "each way) do not span the Stribeck region: fitted "
            f"{'F_c and k_f' if model == 'coulomb+viscous' else 'F_c only'}; "
            "F_s, v_s and delta need moves at three or more speeds from well below to well "
            "above the Stribeck speed",
            EpidWarning,
            stacklevel=3,
        )
    return model


def _names(model: str, sides: bool, bias: bool) -> list[str]:
    """Fitted parameter names: ``F_c+``/``F_c-`` for one direction's, then shared ones."""
    base = {"stribeck": ["F_c", "F_s", "v_s"], "coulomb+viscous": ["F_c"], "coulomb": ["F_c"]}
    names = [f"{k}{s}" for k in base[model] for s in ("+", "-")] if sides else base[model]
    names += {"stribeck": ["delta", "k_f"], "coulomb+viscous": ["k_f"], "coulomb": []}[model]
    return names + (["bias"] if bias else [])


def _model(v: np.ndarray, names: list[str], model: str):
    """F_f(v; p) for the parameter vector p named ``names``."""
    sgn = np.sign(v)
    av = np.abs(v)
    pos = sgn > 0
    idx = {k: i for i, k in enumerate(names)}

    def get(p: np.ndarray, k: str) -> np.ndarray | float:
        if k in idx:
            return p[idx[k]]
        return np.where(pos, p[idx[f"{k}+"]], p[idx[f"{k}-"]])

    def f(p: np.ndarray) -> np.ndarray:
        F_c = get(p, "F_c")
        out = F_c
        if model == "stribeck":
            F_s, v_s = get(p, "F_s"), get(p, "v_s")
            out = F_c + (F_s - F_c) * np.exp(-((av / v_s) ** p[idx["delta"]]))
        if "k_f" in idx:
            out = out + p[idx["k_f"]] * av
        out = sgn * out
        return out + (p[idx["bias"]] if "bias" in idx else 0.0)

    return f


def _fit_nonlinear(
    v: np.ndarray, F: np.ndarray, w: np.ndarray, names: list[str], bias: bool
) -> tuple:
    from scipy import optimize

    f = _model(v, names, "stribeck")
    sw = np.sqrt(w)
    av, sgn = np.abs(v), np.sign(v)
    m = F * sgn - (np.mean(F) if bias else 0.0) * sgn
    fast = av >= np.median(av)
    k0, c0 = np.polyfit(av[fast], m[fast], 1) if fast.sum() >= 2 else (0.0, np.mean(m))
    k0 = max(float(k0), 0.0)
    c0 = max(float(c0), 1e-3)
    s0 = max(float(m[np.argmin(av)]), c0)
    start = {"F_c": c0, "F_s": s0, "delta": 1.0, "k_f": k0, "bias": 0.0}
    lo = {"F_c": 0.0, "F_s": 0.0, "v_s": 1e-5, "delta": 0.3, "k_f": 0.0, "bias": -np.inf}
    hi = {"F_c": np.inf, "F_s": np.inf, "v_s": 10.0 * av.max(), "delta": 10.0, "k_f": np.inf,
          "bias": np.inf}  # fmt: skip
    base = [k.rstrip("+-") for k in names]
    lb = np.array([lo[k] for k in base])
    ub = np.array([hi[k] for k in base])
    best = None
    for vs0 in np.geomspace(max(av.min(), 1e-4), av.max(), 5):
        for d0 in (1.0, 2.0):
            p0 = np.array([vs0 if k == "v_s" else (d0 if k == "delta" else start[k]) for k in base])
            p0 = np.clip(p0, lb + 1e-12, ub - 1e-12)
            try:
                res = optimize.least_squares(
                    lambda p: sw * (f(p) - F), p0, bounds=(lb, ub), x_scale="jac", max_nfev=4000
                )
            except (ValueError, np.linalg.LinAlgError):
                continue
            if best is None or res.cost < best.cost:
                best = res
    if best is None or not np.all(np.isfinite(best.x)):
        raise FitError("the Stribeck fit did not converge; check the segments (--plot)")
    return best.x, best.jac, best.fun


def _fit_linear(v: np.ndarray, F: np.ndarray, w: np.ndarray, names: list[str]) -> tuple:
    sgn = np.sign(v)
    cols = []
    for k in names:
        if k == "F_c":
            cols.append(sgn)
        elif k == "F_c+":
            cols.append(np.where(sgn > 0, sgn, 0.0))
        elif k == "F_c-":
            cols.append(np.where(sgn < 0, sgn, 0.0))
        elif k == "k_f":
            cols.append(v)
        elif k == "bias":
            cols.append(np.ones_like(v))
    sw = np.sqrt(w)
    J = np.column_stack(cols) * sw[:, None]
    p, *_ = np.linalg.lstsq(J, sw * F, rcond=None)
    return p, J, J @ p - sw * F


def _weights(segments: list[Segment]) -> np.ndarray:
    """Least-squares weights 1 / var(segment mean), normalised to a mean of 1.

    A segment's mean friction is as noisy as its scatter over its samples allows
    (F_std^2 / n): short fast moves count less than long slow ones, which is what makes
    k_f's interval honest (with equal weights it came out half as wide as the scatter of
    k_f over seeds). The overall scale comes from the weighted residuals.
    """
    var = np.array([max(s.F_std, 1e-9) ** 2 / max(s.n, 1) for s in segments])
    w = 1.0 / var
    return w / w.mean()


def fit_stribeck(
    segments: list[Segment], *, bias: bool = False, by_direction: bool | None = None
) -> StribeckFit:
    """Fit Eq. 2 to the segments' (v, F_f).

    Warns (:class:`~epid.errors.EpidWarning`) when a Stribeck parameter's 95 % interval is
    infinite or wider than twice its value.

    Parameters
    ----------
    segments : list[Segment]
        From :func:`~epid.identify.segments.find_segments`.
    bias : bool
        Also fit a constant force offset (sensor zero error); F_c is then symmetric (module
        docstring).
    by_direction : bool | None
        Fit F_c (F_s, v_s) per direction; None: when both directions are present and no bias
        is fitted.

    Returns
    -------
    StribeckFit
        The model chosen (``"stribeck"``, ``"coulomb+viscous"`` or ``"coulomb"``), its values
        (SI: N, m/s, N*s/m) with 95 % intervals, the RMS residual [N] and, by direction, the
        asymmetries.

    Raises
    ------
    DataError
        Fewer than two segments, (with ``bias`` or ``by_direction``) only one direction, or
        both ``bias`` and ``by_direction``.
    FitError
        The least-squares problem did not converge.
    """
    from scipy.special import stdtrit  # scipy.stats takes seconds to import

    if len(segments) < 2:
        raise DataError(
            f"only {len(segments)} stretch(es) of constant velocity found; the log needs "
            "constant-speed moves at several speeds, both ways"
        )
    v = np.array([s.v for s in segments])
    F = np.array([s.F_f for s in segments])
    both = bool((v > 0).any() and (v < 0).any())
    if bias and not both:
        raise DataError("a force bias needs moves in both directions; drop --bias")
    if by_direction is None:
        by_direction = both and not bias
    if by_direction and not both:
        raise DataError("friction by direction needs moves in both directions")
    if by_direction and bias:
        raise DataError(
            "a force bias and a direction asymmetry of F_c look the same in the data; "
            "fit one of them"
        )
    sides = 2 if by_direction else 1
    model = _choose_model(v, 1 if bias else 0, sides)
    names = _names(model, by_direction, bias)
    w = _weights(segments)
    if model == "stribeck":
        p, J, r = _fit_nonlinear(v, F, w, names, bias)
    else:
        p, J, r = _fit_linear(v, F, w, names)

    n = len(v)
    dof = n - len(p)
    rms = float(np.sqrt(np.mean(r * r / w)))
    cov = np.full((len(p), len(p)), np.inf)
    if dof > 0:
        s2 = float(r @ r) / dof
        try:
            cov = s2 * np.linalg.inv(J.T @ J)
        except np.linalg.LinAlgError:
            pass
    tq = float(stdtrit(max(dof, 1), 0.975))
    values, ci, asym, asym_ci, side_ci = _report(names, p, cov, tq if dof > 0 else math.inf)
    out = StribeckFit(
        F_c=values["F_c"],
        F_s=values.get("F_s"),
        v_s=values.get("v_s"),
        delta=values.get("delta"),
        k_f=values.get("k_f"),
        ci=ci,
        bias=values.get("bias"),
        rms=rms,
        model=model,
        segments=tuple(segments),
        asym=asym,
        asym_ci=asym_ci,
        side_ci=side_ci,
    )
    if model == "stribeck":
        for name in NAMES:
            lo_, hi_ = ci[name]
            val = values[name]
            if not math.isfinite(hi_ - lo_) or (val != 0 and (hi_ - lo_) > 2.0 * abs(val)):
                warnings.warn(
                    f"{name} = {val:.4g} {UNITS[name]} is poorly determined "
                    f"(95 % interval {lo_:.4g} .. {hi_:.4g}); add speeds near the Stribeck "
                    "speed",
                    EpidWarning,
                    stacklevel=2,
                )
    return out


def _report(names: list[str], p: np.ndarray, cov: np.ndarray, tq: float):
    """Values and intervals of the mean and (by direction) the asymmetry of each parameter:
    a linear transform of p and its covariance (mean = (p+ + p-)/2, asym = (p+ - p-)/2)."""
    rows, labels = [], []
    for k in dict.fromkeys(n.rstrip("+-") for n in names):
        if k in names:
            e = np.zeros(len(names))
            e[names.index(k)] = 1.0
            rows.append(e)
            labels.append((k, "value"))
        else:
            ip, im = names.index(f"{k}+"), names.index(f"{k}-")
            for kind, a, b in (("value", 0.5, 0.5), ("asym", 0.5, -0.5), ("+", 1, 0), ("-", 0, 1)):
                e = np.zeros(len(names))
                e[ip], e[im] = a, b
                rows.append(e)
                labels.append((k, kind))
    T = np.array(rows)
    est = T @ p
    with np.errstate(invalid="ignore"):
        var = np.einsum("ij,jk,ik->i", T, np.where(np.isfinite(cov), cov, 0.0), T)
    finite = np.all(np.isfinite(cov))
    values, ci, asym, asym_ci, side_ci = {}, {}, {}, {}, {}
    for (k, kind), x, s2 in zip(labels, est, var, strict=True):
        half = tq * math.sqrt(max(float(s2), 0.0)) if finite else math.inf
        interval = (float(x - half), float(x + half))
        if kind == "value":
            values[k], ci[k] = float(x), interval
        elif kind == "asym":
            asym[k], asym_ci[k] = float(x), interval
        else:
            side_ci[f"{k}{kind}"] = interval
    return values, ci, asym, asym_ci, side_ci


def friction_from_log(
    t: np.ndarray,
    x: np.ndarray,
    F: np.ndarray,
    p_A: np.ndarray,
    p_B: np.ndarray | None,
    *,
    A: float,
    force_sign: float = 1.0,
    bias: bool = False,
    by_direction: bool | None = None,
    where: str = "the log",
    **segment_opts: float,
) -> StribeckFit:
    """Segments and fit in one call: ``F_f = force_sign * F + A (p_A - p_B)``.

    ``p_B`` None means a single chamber (or a vented B). ``force_sign`` -1 is for a load
    cell that reads the slider's push on it (the real Delft rig: friction = p A - F).

    Parameters
    ----------
    t : numpy.ndarray, s
        Sample times.
    x : numpy.ndarray, m
        Slider position.
    F : numpy.ndarray, N
        The load cell's force.
    p_A : numpy.ndarray, Pa
        Chamber A's pressure (relative).
    p_B : numpy.ndarray | None, Pa
        Chamber B's pressure; None: a single chamber, or B vented.
    A : float, m^2
        Piston area.
    force_sign : float
        +1 or -1, the load cell's sign (above).
    bias : bool
        Also fit a constant force offset (:func:`fit_stribeck`).
    by_direction : bool | None
        Fit per direction (:func:`fit_stribeck`); None: when both directions are present.
    where : str
        Names the data in messages (the file name).
    **segment_opts : float
        Passed to :func:`~epid.identify.segments.find_segments` (``v_min``, ``tol``,
        ``min_duration``, ``trim``, ``window``).

    Returns
    -------
    StribeckFit
        As :func:`fit_stribeck`.

    Raises
    ------
    DataError
        Fewer than 20 samples or fewer than two stretches of constant velocity, or as
        :func:`fit_stribeck`.
    FitError
        As :func:`fit_stribeck`.
    """
    t = np.asarray(t, dtype=float)
    p_L = np.asarray(p_A, dtype=float) - (0.0 if p_B is None else np.asarray(p_B, dtype=float))
    F_f = force_sign * np.asarray(F, dtype=float) + A * p_L
    if len(t) < 20:
        raise DataError(f"{where}: only {len(t)} samples; a friction log needs moves")
    segs = find_segments(t, x, F_f, **segment_opts)
    if len(segs) < 2:
        raise DataError(
            f"{where}: found {len(segs)} stretch(es) of constant velocity; the log needs "
            "constant-speed moves (at least 0.15 s each) at several speeds, both ways"
        )
    return fit_stribeck(segs, bias=bias, by_direction=by_direction)
