"""What this rig can reach (:mod:`epid.sim.reach`), as ``epid tune`` and ``epid export-c``
print it: a table in mm, a ``reach`` object in ``--json`` (SI, with its units), and a
warning on stderr when the accuracy to expect exceeds ``[target] tolerance``."""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from epid.params import Project
    from epid.sim.reach import Reach

__all__ = ["json_units", "predict", "print_reach", "warn"]


def predict(project: Project, loaded: bool) -> Reach | None:
    """The :class:`~epid.sim.reach.Reach` of ``project`` (None, with a note on stderr, when
    the adaptive law refuses it); warns (an EpidWarning) when it exceeds the tolerance."""
    from epid.cli.common import say
    from epid.sim.reach import reach_or_none

    res, why = reach_or_none(project, loaded)
    if res is None:
        say(f"epid: reach: not predicted ({why})")
        return None
    return warn(res)


def warn(res: Reach | None) -> Reach | None:
    """Warn (an EpidWarning) when ``res`` exceeds the tolerance; returns ``res``."""
    from epid.errors import EpidWarning

    text = None if res is None else res.warning()
    if text is not None:
        warnings.warn(text, EpidWarning, stacklevel=2)
    return res


def json_units(res: Reach) -> dict[str, str]:
    """The units of the ``reach`` object in --json, as ``reach.KEY``."""
    return {f"reach.{k}": u for k, u in res.units().items()}


def print_reach(res: Reach) -> None:
    """The table in engineering units."""
    import typer

    from epid.cli.render import print_table

    case = "loaded" if res.loaded else "unloaded"
    rows = [
        ("smallest move from rest", res.step, "m",
         f"the law's smallest jump: knob {res.knob:.3g} samples of full drive"),
        ("  of the drive, any knob", res.slip, "m", "the smallest jump the twin makes"),
        ("accuracy to expect", res.accuracy, "m",
         f"worst settled error = move / (1 + give_f {res.give_f:g}) + count / 2"),
        ("one ADC count", res.count, "m", ""),
        ("[target] tolerance", res.tolerance, "m", "EXCEEDED" if res.exceeds else "ok"),
    ]  # fmt: skip
    rows += [(f"  with {lv.name}", lv.accuracy, "m", f"{lv.change}: {lv.verdict(res.accuracy)}")
             for lv in res.levers]  # fmt: skip
    typer.echo("")
    print_table(rows, title=f"what this rig can reach ({case}, adaptive law; epid.sim.reach)")
