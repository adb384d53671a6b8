r"""What this rig can reach: its smallest move from rest and the accuracy to expect.

Said before flashing (issue 19, part 4): ``epid tune``, ``epid export-c`` and the report
print it for the default (adaptive) law, from the identified project alone.

Why a drive has a smallest move. A piston at rest holds until the force exceeds the
breakaway force F_s; once it moves, the friction drops toward F_c (the Stribeck drop of
Eq. 2), while the force cannot fall at once: the valve acts a dead time theta after its
command and its pressure then follows the lag T_p. So every breakaway runs away, and
moves the piston by at least a *slip* s before it sticks again. The adaptive law makes
every move of jumps from rest (:mod:`epid.laws.adaptive`); a position it cannot land on
with a jump it cannot reach.

Definitions (SI; c = 1/(K_m K_AD) is one ADC count).

- **jump J(u)** [m]: the distance one jump of the adaptive law with knob u moves the
  identified drive from rest. Simulated on the law's twin
  (:func:`epid.laws.adaptive.prior.twin_project`: the simulator with the identified valve curve,
  T_p, dead time, F_s, F_c, moving mass and the project's k_f, v_s, delta; sensor noise
  off) with the law's own reference controller, as :func:`epid.laws.twin.jump` makes the
  law's prior: the preload F_s (1 - gap) - gap_abs, u samples of full drive, the brake
  guard, the brake, and the distance read when the piston rests again.
- **the law's smallest move from rest** ``step`` [m]: the law keeps J at its ``knots``
  and uses a *cliff* of that table (a segment that rises by more than 2 ``allow`` = 1 mm)
  only at its ends (:meth:`~epid.laws.adaptive.AdaptiveController._u_for`). With u_1 the
  first knot whose jump reaches a count and u_0 the knot below it: when u_0 .. u_1 is a
  cliff, ``step`` = J(u_1), the smallest jump the law will make; otherwise the law
  interpolates, and ``step`` = ``slip``.
- **the drive's smallest move** ``slip`` [m]: u_0 .. u_1 bisected ``N_BISECT`` times for
  the smallest knob whose jump reaches a count; ``slip`` is its jump. On most drives it is
  about one count (J(u) is continuous, if steep); where the Stribeck drop runs away it is
  more (a jump of J). ``step`` >= ``slip``. Jumps below a count (``creep``) are not
  moves: the law cannot see them.
- **accuracy to expect** ``accuracy`` [m]: the worst settled error, |x - x_ref| at rest,
  that the law is expected to end a move with::

      accuracy = step / (1 + give_f) + c / 2

  Derivation. Jumps of every size from ``step`` up can be made (J(u) grows with u past
  u_1, and the law interpolates there), so an error e >= step is closed by a jump. An
  error e < step can only be jumped across: the piston lands step - e beyond the target.
  The law jumps across when that lands nearer than ``give_f`` times the error now (its
  give-up rule, :class:`~epid.laws.adaptive.AdaptiveParams` ``give_f`` = 0.8), i.e. when
  step - e < give_f e, e > step / (1 + give_f); otherwise it holds, vented. The largest
  error it keeps is therefore step / (1 + give_f), and a jump across lands nearer. The
  position is known to a count, rounded: half a count more. For a drive whose smallest
  move is one count that is 1.06 counts (0.26 mm on the paper's chain); for the paper's
  drive unloaded (a cliff from 0.02 mm at knob 1.5 to 1.27 mm at 1.75) 0.83 mm.
  No constant is fitted: give_f, allow and the knots are the law's (chosen on the rig
  family's design seeds), and the prediction is validated on the VALIDATION seeds
  1000-1099 by ``bench/bench_reach.py`` against each rig's measured worst settled error
  (README, "What this rig can reach").

What would help (:class:`Lever`), each the same prediction on a changed project:

- ``supply``: a supply pressure 30 % lower (the valve's saturation p_sat with it, and so
  its usable top u_hi = u_dz + p_sat / slope - knee_hi): the full drive pushes less
  hard, so the force overshoots F_s less during the dead time, but it also rises more
  slowly and brakes with less. Not below what still pushes ``SUPPLY_MARGIN`` (1.25, the
  rig family's plausibility margin) times F_s. On the bench (``bench_reach.py
  --levers 12``) it made 10 of the 11 worst rig-loads worse, and is predicted to help on 3;
- ``valve``: a valve 30 % faster (T_p and the dead time theta x 0.7): the force falls
  sooner after the breakaway. On the bench it helped on 11 of the 12 worst rig-loads
  (predicted to help on 11; the predicted error is mostly the larger);
- ``bias``: the law's bias pressure p_b (around which both valves make the force) raised
  by ``BIAS_STEP`` = 50 kPa: stiffer air in both chambers holds the piston back as it
  slips. The bias is a constant of the law, not of the project: this lever is for the
  law's designer (not checked on the bench: the export has no such option).

Cost: the jumps up to the first knot that moves a count and the bisection, 5-20 jumps of
a few hundred simulated milliseconds from one drive set up once: 0.05-0.3 s of CPU per
load on this machine (bench_reach.py prints the figures), and up to as much again for each
lever (levers are computed only when the accuracy exceeds the tolerance).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from epid.errors import EpidError

if TYPE_CHECKING:
    from epid.laws.adaptive.params import AdaptiveParams
    from epid.params import Project

__all__ = ["BIAS_STEP", "N_BISECT", "SPEED_UP", "SUPPLY_DROP", "SUPPLY_MARGIN", "Lever",
           "Moves", "Reach", "accuracy_of", "reach", "reach_or_none", "readme_section",
           "smallest_move", "summary_sentence", "warnings_of"]  # fmt: skip

N_BISECT = 6  # bisections of the knob below the first knot that moves a count: 1/64
SUPPLY_DROP = 0.3  # the supply lever: 30 % lower
SUPPLY_MARGIN = 1.25  # the lowest supply still pushes this many times F_s (epid.sim.rigs)
SPEED_UP = 0.3  # the valve lever: T_p and theta 30 % shorter
BIAS_STEP = 50e3  # Pa, the bias lever


@dataclass(frozen=True)
class Lever:
    """A change that may help (a what-if), and the prediction with it.

    name : str            "supply", "valve" or "bias"
    change : str          the change in words, with its numbers
    step : float, m       the law's smallest move from rest with it
    accuracy : float, m   the accuracy to expect with it
    """

    name: str
    change: str
    step: float
    accuracy: float

    def verdict(self, accuracy: float) -> str:
        """The word "helps" when its accuracy is better than ``accuracy`` [m] (the rig's), else
        "does not help"."""
        return "helps" if self.accuracy < accuracy else "does not help"

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class Reach:
    """The smallest move from rest and the accuracy to expect (module docstring).

    loaded : bool
    step : float, m         smallest move from rest of the law (at least one count)
    knob : float, samples   the knob of the adaptive law that makes it
    slip : float, m         smallest move from rest of the drive, any knob (<= step)
    creep : float, m        the largest jump below one count (no move the law can see)
    accuracy : float, m     expected worst settled error, step / (1 + give_f) + count / 2
    count : float, m        one ADC count
    give_f : float, 1       the law's give-up fraction (its constant)
    tolerance : float, m    ``[target] tolerance``
    levers : tuple of Lever what would help (empty when not asked for)
    """

    loaded: bool
    step: float
    knob: float
    slip: float
    creep: float
    accuracy: float
    count: float
    give_f: float
    tolerance: float
    levers: tuple[Lever, ...] = ()

    @property
    def exceeds(self) -> bool:
        """The accuracy to expect is worse than the tolerance."""
        return not self.accuracy <= self.tolerance

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["levers"] = [lv.to_dict() for lv in self.levers]
        d["exceeds"] = self.exceeds
        return d

    @staticmethod
    def units() -> dict[str, str]:
        u = {k: "m" for k in ("step", "slip", "creep", "accuracy", "count", "tolerance")}
        u.update({"knob": "samples of full drive", "give_f": "1", "levers.step": "m",
                  "levers.accuracy": "m"})  # fmt: skip
        return u

    def warning(self) -> str | None:
        """The warning when the accuracy exceeds the tolerance, with what would help."""
        if not self.exceeds:
            return None
        case = "loaded" if self.loaded else "unloaded"
        text = (
            f"reach ({case}): this drive is expected to end moves up to {_mm(self.accuracy)} "
            f"from the target, more than [target] tolerance = {_mm(self.tolerance)}: the "
            f"adaptive law's smallest move from rest is {_mm(self.step)} (after the "
            "breakaway the friction drops from F_s to F_c while the valve's dead time and lag "
            "hold the force)"
        )
        good = [lv for lv in self.levers if lv.accuracy < self.accuracy]
        bad = [lv for lv in self.levers if not lv.accuracy < self.accuracy]
        if good:
            helps = "; ".join(f"{lv.change}: {_mm(lv.accuracy)}" for lv in good)
            text += f". What would help, predicted the same way: {helps}"
        if bad:
            worse = "; ".join(f"{lv.change} ({_mm(lv.accuracy)})" for lv in bad)
            text += f". {'Not' if good else 'Nothing of these helps'}: {worse}"
        return text


def _mm(x: float) -> str:
    return "infinite" if not math.isfinite(x) else f"{x * 1e3:.2f} mm"


# ------------------------------------------------------------------------------ the jumps


class _Twin:
    """The law's twin of ``p`` (:func:`epid.laws.adaptive.prior.twin_project`), ready to jump: one
    drive at rest, copied for every jump (its set-up is most of a jump's cost)."""

    def __init__(self, p: AdaptiveParams, consts: dict[str, Any] | None = None) -> None:
        from epid.laws.adaptive.prior import rest_drive

        self.p, self.consts = p, dict(consts or {})
        self.x0 = 0.3 * p.stroke
        self.drive = rest_drive(p, None, self.x0)

    def jump(self, u: float) -> float:
        """The distance [m] one jump of knob ``u`` moves the twin from rest toward +x: the
        law's jump as :func:`epid.laws.twin.jump` makes it, the law's constants changed by
        ``consts``."""
        import copy

        from epid.laws.adaptive.prior import jump_from

        return jump_from(self.p, copy.deepcopy(self.drive), self.x0, u, self.consts)


@dataclass(frozen=True)
class Moves:
    """The jumps of one drive from rest (module docstring), SI.

    step : float, m        the law's smallest move: the jump at the first knot that moves
                           a count, when the table's segment below it is a cliff (the law
                           uses a cliff's ends only); else ``slip``
    step_knob : float, samples  its knob
    slip : float, m        the drive's smallest visible jump of any knob (bisected)
    knob : float, samples  its knob
    creep : float, m       the largest jump below one count
    """

    step: float
    step_knob: float
    slip: float
    knob: float
    creep: float


def smallest_move(
    p: AdaptiveParams, consts: dict[str, Any] | None = None, slip: bool = True
) -> Moves:
    """The jumps of the adaptive law's params ``p`` on its twin (module docstring), the
    law's constants changed by ``consts``; inf where no knob moves a count. ``slip``
    False skips the bisection where the law's step does not need it (a cliff): ``slip``
    and ``knob`` are then the knot's.

    Parameters
    ----------
    p : AdaptiveParams
        The adaptive law's parameters (its knots, one count [m], ``allow`` [m], and the
        identified drive its twin is made from).
    consts : dict[str, Any] | None
        The law's constants to change for the jumps; None: the law's own.
    slip : bool
        Bisect for the drive's smallest move even where the law's step is a cliff's end.

    Returns
    -------
    Moves
        ``step`` and ``slip`` [m] with their knobs [samples], and ``creep`` [m]; the
        distances and knobs are inf when no knot's jump reaches a count.
    """
    twin = _Twin(p, consts)
    count = p.count
    below, lo = 0.0, None  # the largest knot jump below a count, its knot
    for u in p.knots:
        j = twin.jump(u)
        if j >= count:
            knot, j_knot = u, j
            break
        below, lo = max(below, j), u
    else:
        return Moves(math.inf, math.inf, math.inf, math.inf, below)
    hi, j_hi, creep = knot, j_knot, below
    cliff = j_knot - below > 2.0 * p.allow  # a cliff of the table (the law's "cliff")
    if lo is not None and (slip or not cliff):
        for _ in range(N_BISECT):
            mid = 0.5 * (lo + hi)
            j = twin.jump(mid)
            if j >= count:
                hi, j_hi = mid, j
            else:
                lo, creep = mid, max(creep, j)
    if cliff:
        return Moves(j_knot, knot, j_hi, hi, creep)
    return Moves(j_hi, hi, j_hi, hi, creep)


def accuracy_of(step: float, count: float, give_f: float) -> float:
    """The accuracy to expect [m]: step / (1 + give_f) + count / 2 (module docstring).

    Parameters
    ----------
    step : float, m
        The law's smallest move from rest.
    count : float, m
        One ADC count.
    give_f : float, 1
        The law's give-up fraction.

    Returns
    -------
    float, m
        The expected worst settled error.
    """
    return step / (1.0 + give_f) + 0.5 * count


# ------------------------------------------------------------------------------ the front


def _lever(name: str, change: str, q: Any, consts: dict[str, Any] | None = None) -> Lever:
    m = smallest_move(q, consts, slip=False)
    return Lever(name, change, m.step, accuracy_of(m.step, q.count, q.give_f))


def _levers(project: Project, loaded: bool, p: AdaptiveParams) -> list[Lever]:
    """What would help (module docstring), each predicted."""
    from epid.laws.adaptive.params import KNOTS, AdaptiveParams

    out: list[Lever] = []
    va = project.valve
    # a lower supply: p_sat and the usable top u_hi with it, not below SUPPLY_MARGIN F_s
    u_min = va.u_dz + SUPPLY_MARGIN * p.F_s / (p.A * va.slope)
    drop = SUPPLY_DROP
    u_hi = va.u_dz + (1.0 - drop) * va.p_sat / va.slope - va.knee_hi
    if u_hi < u_min:
        u_hi = u_min
        drop = 1.0 - (u_hi - va.u_dz + va.knee_hi) * va.slope / va.p_sat
    if drop >= 0.05 and p.u_lo < u_hi < p.u_hi:
        out.append(_lever("supply", f"a supply {100 * drop:.0f} % lower (the valve's top "
                          f"u_hi {p.u_hi:.2f} -> {u_hi:.2f} V)", dataclasses.replace(p,
                          u_hi=u_hi)))  # fmt: skip
    # a faster valve: T_p and theta shorter
    k = 1.0 - SPEED_UP
    theta = math.floor(p.theta * k * 1e3 + 0.5) * 1e-3  # the simulator's whole ms
    faster = project.updated("pressure", {"T_p": p.T_p * k, "theta": theta}, source="reach")
    q = AdaptiveParams.from_project(faster, loaded, prior=[0.0] * len(KNOTS))
    out.append(_lever("valve", f"a valve {100 * SPEED_UP:.0f} % faster (T_p {p.T_p * 1e3:.0f}"
                      f" -> {q.T_p * 1e3:.0f} ms, dead time {p.theta * 1e3:.0f} -> "
                      f"{theta * 1e3:.0f} ms)", q))  # fmt: skip
    # more bias: the law's bias pressure p_b
    pb = float(p.float32_constants()["p_b"])
    out.append(_lever("bias", f"the law's bias pressure {BIAS_STEP / 1e3:.0f} kPa higher "
                      f"({pb / 1e3:.0f} -> {(pb + BIAS_STEP) / 1e3:.0f} kPa)", p,
                      {"p_b": np.float32(pb + BIAS_STEP)}))  # fmt: skip
    return out


def reach(project: Project, loaded: bool = False, levers: bool | None = None) -> Reach:
    """The smallest move from rest and the accuracy to expect (module docstring).

    Parameters
    ----------
    project : Project
        The identified project.
    loaded : bool
        The load case (its F_s, F_c and moving mass).
    levers : bool | None
        Also what would help (three more predictions); None: only when the accuracy
        exceeds ``[target] tolerance``.

    Returns
    -------
    Reach

    Raises
    ------
    EpidError
        When the adaptive law cannot be made for the project (its message says why).
    """
    from epid.laws.adaptive.params import KNOTS, AdaptiveParams

    p = AdaptiveParams.from_project(project, loaded, prior=[0.0] * len(KNOTS))
    m = smallest_move(p)
    acc = accuracy_of(m.step, p.count, p.give_f)
    tol = float(project.target.tolerance)
    res = Reach(loaded, m.step, m.step_knob, m.slip, m.creep, acc, p.count, p.give_f, tol)
    if levers or (levers is None and res.exceeds):
        res = dataclasses.replace(res, levers=tuple(_levers(project, loaded, p)))
    return res


def reach_or_none(project: Project, loaded: bool = False) -> tuple[Reach | None, str]:
    """:func:`reach`, or None and the reason when the adaptive law refuses the project.

    Parameters
    ----------
    project : Project
        The identified project.
    loaded : bool
        The load case.

    Returns
    -------
    tuple[Reach | None, str]
        The prediction (with what would help when it exceeds the tolerance) and ``""``; or
        None and the refusal's message (any :class:`~epid.errors.EpidError`).
    """
    try:
        return reach(project, loaded), ""
    except EpidError as exc:
        return None, str(exc)


def readme_section(res: Reach | None, why: str, law: str) -> str:
    """The exported folder's paragraph (markdown) on what this rig can reach: ``res``
    (None: not predicted, ``why`` says why) for law ``law``.

    Parameters
    ----------
    res : Reach | None
        The prediction; None: not predicted.
    why : str
        Why not (used when ``res`` is None).
    law : str
        The exported law; ``"adaptive"`` and ``"combined"`` (whose moves the adaptive
        law's jumps end) are predicted.

    Returns
    -------
    str
        The paragraph: step, slip and accuracy in mm, against ``[target] tolerance``, and
        what would help when it exceeds it.
    """
    if law not in ("adaptive", "combined"):
        return (
            f"Not predicted for the {law} law: the prediction (`epid.sim.reach`) is the "
            "adaptive law's jumps' (they end the combined law's moves too: `epid export-c` "
            "without `--law`, or `--law adaptive`)."
        )
    if res is None:
        return f"Not predicted: {why}."
    text = (
        f"Predicted from the identified project before flashing (`epid.sim.reach`; `epid "
        f"tune` prints the same): the law's smallest move from rest is {_mm(res.step)} (a "
        f"jump of knob {res.knob:.3g} samples of full drive; the drive's own smallest jump, "
        f"any knob, is {_mm(res.slip)}), so expect moves to end within {_mm(res.accuracy)} "
        f"of the target ({_mm(res.step)} / (1 + {res.give_f:g}) + half a count, "
        f"{_mm(res.count / 2)}): "
    )
    if not res.exceeds:
        return text + f"within [target] tolerance = {_mm(res.tolerance)}."
    text += f"**more than [target] tolerance = {_mm(res.tolerance)}**."
    if res.levers:
        text += " Predicted the same way, with\n\n" + "\n".join(
            f"- {lv.change}: {_mm(lv.accuracy)} ({lv.verdict(res.accuracy)})" for lv in res.levers
        )
    return text


_LAST: list[tuple[Any, list[Reach]]] = []  # the last project's, for the report's two uses


def _both(project: Project) -> list[Reach]:
    """Both loads' predictions (the last project's kept: the report asks twice)."""
    if _LAST and _LAST[0][0] is project:
        return _LAST[0][1]
    out = []
    for loaded in (False, True):
        res, _ = reach_or_none(project, loaded)
        if res is not None:
            out.append(res)
    _LAST[:] = [(project, out)]
    return out


def summary_sentence(project: Project) -> tuple[str, bool] | None:
    """The report's sentence on both loads (text, good news), None when not predicted.

    Parameters
    ----------
    project : Project
        The identified project (both load cases are predicted; the last project's
        predictions are reused).

    Returns
    -------
    tuple[str, bool] | None
        The sentence (worst error and smallest move per load, in mm) and whether both are
        within the tolerance; None when neither load could be predicted.
    """
    both = _both(project)
    if not both:
        return None
    parts = ", ".join(f"{'loaded' if r.loaded else 'unloaded'} {_mm(r.accuracy)} (smallest "
                      f"move {_mm(r.step)})" for r in both)  # fmt: skip
    ok = not any(r.exceeds for r in both)
    word = "within" if ok else "MORE than"
    text = (f"Predicted reach (adaptive law): worst error {parts}; "
            f"{word} the tolerance {_mm(both[0].tolerance)}.")  # fmt: skip
    return text, ok


def warnings_of(project: Project) -> list[str]:
    """The report's notes: each load's warning (with what would help), if any.

    Parameters
    ----------
    project : Project
        The identified project (both load cases are predicted).

    Returns
    -------
    list[str]
        One warning per load whose expected accuracy exceeds ``[target] tolerance``; empty
        when none does (or neither load is predicted).
    """
    return [w for r in _both(project) for w in [r.warning()] if w is not None]
