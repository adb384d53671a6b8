"""What a controller law is: one entry per law, the one place every part of epid reads.

A :class:`Law` names, for one law, its parameters (a frozen dataclass with
``from_project(project, loaded, **overrides)``), its Python reference controller (``init(adc)``,
``step(adc, ref_m) -> (dac_a, dac_b, flags)``), its C templates and the function that fills
them, the size of its C state, its default footprint limits on the Cortex-M4F, what its
outputs may be (one valve at a time, or both) and what the back-to-back and fault checks
need to drive every phase of it. The export (:mod:`epid.codegen.export`), the checks
(:mod:`epid.codegen.check`), the closed loop (:func:`epid.sim.closedloop.run_loop`), the
chain (``epid demo`` / ``epid run``) and the CLI's ``--law`` choices all read :data:`LAWS`.

Functions and classes are named as ``"module:attribute"`` and imported only when used, so
this module imports neither numpy nor a law (``epid --help`` stays fast); nothing registers
itself on import. Adding a law is one package ``epid/laws/<name>/`` (its parameters and
reference controller, its C values and templates, what its checks drive) plus one entry
here: docs/DEVELOPING.md, "Adding a law".

The default law (:data:`DEFAULT_LAW`) is the combined law: the damping-optimum I-PD of
``[controller]`` drives a long move, the adaptive law's jumps end it; on the rig family's
validation seeds it is ahead of the adaptive law in moves within 1 mm and within a count
and settles a 200 mm move in 1.21 / 1.54 s against 1.69 / 2.26 s (README, "Controller
laws"). ``--law adaptive`` keeps the adaptive law, ``--law paper`` the paper's.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeAlias

from epid.errors import DataError, UsageError

if TYPE_CHECKING:  # type names only: the laws are imported when used (module docstring)
    from epid.laws.adaptive.law import AdaptiveController
    from epid.laws.adaptive.params import AdaptiveParams
    from epid.laws.paper.law import IPDController, IPDParams
    from epid.params import Project

__all__ = [
    "CHAIN_LAWS",
    "DEFAULT_LAW",
    "LAWS",
    "VALVES_BOTH",
    "VALVES_ONE",
    "Law",
    "LawController",
    "LawParams",
    "choices_text",
    "get",
    "law_of",
    "make_params",
    "names",
    "resolve",
]

#: A law's parameters: the paper's I-PD and the improved law (:class:`IPDParams` and its
#: subclass), the adaptive and the combined law (:class:`AdaptiveParams` and its subclass).
#: A string, so that naming it imports no law; a new law's parameter class joins it here.
LawParams: TypeAlias = "IPDParams | AdaptiveParams"
#: A law's Python reference controller (``init(adc)``, ``step(adc, ref_m)``), made by
#: :meth:`Law.make_controller`.
LawController: TypeAlias = "IPDController | AdaptiveController"

#: At most one valve is driven at a time; the other is vented (0 V).
VALVES_ONE = "one"
#: Both valves may be driven at once (around a bias pressure).
VALVES_BOTH = "both"


#: what the combined law shares with the adaptive law (one Python reference and one C
#: template; the combined law's MOVE is a compile-time switch of it)
_ADAPTIVE_SHARED: dict[str, Any] = {
    "prior": "epid.laws.adaptive.prior:with_prior",
    "controller": "epid.laws.adaptive.law:AdaptiveController",
    "templates": (
        "laws/adaptive/templates/ctrl_adaptive.h",
        "laws/adaptive/templates/ctrl_adaptive.c",
    ),
    "values": "epid.laws.adaptive.c_values:template_values",
    "readme": "epid.laws.adaptive.checks:readme_rows",
    "state_bytes": "epid.laws.adaptive.c_values:state_bytes",
}
#: and what their checks drive
_ADAPTIVE_CHECKS: dict[str, Any] = {
    "valves": VALVES_BOTH,
    "sequences": "epid.laws.adaptive.sequences:sequences",
    "coverage": "epid.laws.adaptive.checks:coverage",
    "faults": "epid.laws.adaptive.checks:fault_scenarios",
    "phase_of": "epid.laws.adaptive.checks:phase_of",
    "step_note": "epid.laws.adaptive.checks:step_note",
}


def resolve(ref: str) -> Any:
    """The object ``"module:attribute"`` names (imported now).

    Parameters
    ----------
    ref : str
        ``"module:attribute"`` (``"epid.laws.paper.law:IPDController"``).

    Returns
    -------
    Any
        The attribute, its module imported now.

    Raises
    ------
    ImportError, AttributeError
        The module or the attribute does not exist (a defect of the registry entry).
    """
    module, _, attr = ref.partition(":")
    return getattr(importlib.import_module(module), attr)


@dataclass(frozen=True)
class Law:
    """One controller law: everything export, checks, chain and CLI need to know of it.

    name : str             the ``--law`` value and ``params.law``
    title : str            how reports name it ("the paper's I-PD")
    help : str             one line for ``--law`` help
    params : str           its parameter dataclass, ``"module:Class"``, with
                           ``from_project(project, loaded, **overrides)`` (no simulator)
    prior : str            ``"module:function"(params) -> params``: the step after
                           ``from_project`` that completes them from a simulation of the
                           identified drive (the adaptive law's jump prior); "" for none
    controller : str       its reference controller class, ``"module:Class"(params)``
    templates : tuple      the C templates (header, source), paths under epid/
    values : str           ``"module:function"(project, loaded, params) -> dict``: the
                           template values beyond the common ones (``constants``, ...)
    readme : str           ``"module:function"(project, loaded, params) -> rows`` of the
                           generated README's table (quantity, value, source)
    state_bytes : int|str  sizeof the C state on the Cortex-M4F [byte]: ``"module:NAME"``
                           of the law's int, or ``"module:function"(params) -> int`` where
                           it depends on them
    footprint : tuple      (text, state) goals [byte] of ``bench/bench_instructions.py``
                           (a benchmark: a user's footprint check is judged on the target's
                           memory, ``[target] flash`` / ``ram``)
    instructions : int     goal of ``bench/bench_instructions.py``: the most instructions of
                           one step at worst (a benchmark, never a user's verdict)
    gains : bool           the law runs the I-PD gains ``[controller.*]`` (K_R, T_1, T_D):
                           ``export-c`` retunes them when stale, and ``--check`` judges
                           their sampled loop with the dead time (the linear-loop check)
    valves : str           :data:`VALVES_ONE` or :data:`VALVES_BOTH`
    validate : str         ``"module:function"(params)``: UsageError unless the C can hold
                           them ("" for none)
    sequences : str        ``"module:function"(params) -> ops``: the back-to-back input that
                           drives the phases a closed loop may not visit ("" for none)
    coverage : str         ``"module:function"(params, ops) -> Coverage``: what a sequence
                           covers, and what it must ("" for none)
    faults : str           ``"module:function"(params) -> scenarios``: faults in every phase
                           of the law, beyond the common ones ("" for none)
    phase_names : str      ``"module:NAME"`` of the law's phases (a tuple of names, named
                           in the fault check's figure; :attr:`phases` reads it)
    phase_of : str         ``"module:function"(controller) -> str``: the phase the
                           reference controller is in (the instructions check names the
                           worst step's); "" for a law of one phase (its ``phases[0]``)
    step_note : str        ``"module:function"(before, after, controller) -> str``: what
                           a step did beyond its phases (": brake guard"); "" for none
    action : str           the controller attribute holding the action u_c [V] for the
                           closed loop's ``u_c`` column ("" for none: the column is 0)
    """

    name: str
    title: str
    help: str
    params: str
    controller: str
    templates: tuple[str, str]
    values: str
    readme: str
    state_bytes: int | str
    footprint: tuple[int, int]
    instructions: int
    gains: bool = False
    prior: str = ""
    valves: str = VALVES_ONE
    validate: str = ""
    sequences: str = ""
    coverage: str = ""
    faults: str = ""
    phase_names: str = ""
    phase_of: str = ""
    step_note: str = ""
    action: str = ""

    def make_params(self, project: Project, loaded: bool, **overrides: Any) -> LawParams:
        """The law's parameters for ``project`` (``overrides`` replace fields).

        Without overrides every value came from the project, so a value the law refuses
        is the project's data: a DataError naming the file (exit 1), not the UsageError
        the parameters raise for a field given to them (issue 23)."""
        try:
            params = resolve(self.params).from_project(project, loaded, **overrides)
            if self.prior and overrides.get("prior") is None:
                params = resolve(self.prior)(params)
            return params
        except UsageError as exc:
            if overrides:
                raise
            where = getattr(project, "file_name", "") or "the project"
            raise DataError(f"{where}: {exc}") from None

    def make_controller(self, params: LawParams) -> LawController:
        """A fresh reference controller (not initialised: ``init(adc)`` first)."""
        return resolve(self.controller)(params)

    def state_size(self, params: LawParams) -> int:
        """sizeof the C state [byte] for ``params``."""
        size = self.state_bytes if isinstance(self.state_bytes, int) else resolve(self.state_bytes)
        return int(size if isinstance(size, int) else size(params))

    @property
    def phases(self) -> tuple[str, ...]:
        """The law's phases (imported now from :attr:`phase_names`)."""
        return tuple(resolve(self.phase_names))

    def phase_name(self, controller: LawController) -> str:
        """The phase ``controller`` (this law's reference) is in."""
        return self.call("phase_of", controller) if self.phase_of else self.phases[0]

    def call(self, what: str, *args: Any) -> Any:
        """Call the function of field ``what`` (None when the law has none)."""
        ref = getattr(self, what)
        return resolve(ref)(*args) if ref else None


_IPD = "epid.laws.paper.c_values"
_PAPER = "epid.laws.paper.law"
_IMPROVED = "epid.laws.improved.law"
_IMPROVED_C = "epid.laws.improved.c_values"
LAWS: dict[str, Law] = {
    law.name: law
    for law in (
        Law(
            name="combined",
            title="the combined law",
            help="the damping-optimum I-PD ([controller] K_R, T_1, T_D) drives a move longer "
            "than 20 mm as a force demand, the adaptive law's jumps end it "
            "(epid/laws/adaptive/combined.py)",
            params="epid.laws.adaptive.combined:CombinedParams",
            **_ADAPTIVE_SHARED,
            # goals: the adaptive law's plus its MOVE (about 0.8 KB of text, 16 B of state)
            footprint=(5120, 112),
            instructions=1000,
            gains=True,
            phase_names="epid.laws.adaptive.params:COMBINED_PHASES",
            **_ADAPTIVE_CHECKS,
        ),
        Law(
            name="adaptive",
            title="the adaptive law",
            help="model-based force control with learned jumps and a brake guard, both "
            "valves around a bias pressure (epid/laws/adaptive/)",
            params="epid.laws.adaptive.params:AdaptiveParams",
            **_ADAPTIVE_SHARED,
            # goals (bench/bench_instructions.py, issue 18): 4 KiB of text (today 4065 B),
            # 1000 instructions in the worst step on the M4F (today 3230)
            footprint=(4096, 96),
            instructions=1000,
            phase_names="epid.laws.adaptive.params:PHASES",
            **_ADAPTIVE_CHECKS,
        ),
        Law(
            name="paper",
            title="the paper's I-PD",
            help="the paper's I-PD (Figure 4): one valve at a time by the sign of the action",
            params=f"{_PAPER}:IPDParams",
            controller=f"{_PAPER}:IPDController",
            templates=("laws/paper/templates/ctrl.h", "laws/paper/templates/ctrl.c"),
            values=f"{_IPD}:template_values",
            readme=f"{_IPD}:readme_rows",
            state_bytes=f"{_PAPER}:STATE_BYTES",
            footprint=(1536, 64),
            # the goal on the M4F (bench/bench_instructions.py): the host goal of 150 (its
            # worst 101 and ~40 %) times 1.25, the M4F's count against the host's (125 vs
            # 101 before issue 23's stuck-sensor fault); 159 since it (README)
            instructions=190,
            gains=True,
            phase_names=f"{_PAPER}:PHASES",
            action="u",
        ),
        Law(
            name="improved",
            title="the improved law",
            help="epid 0.1's improved I-PD: in-position window and creep pulses with a "
            "learned preload (epid/laws/improved/)",
            params=f"{_IMPROVED}:ImprovedParams",
            controller=f"{_IMPROVED}:ImprovedController",
            templates=("laws/paper/templates/ctrl.h", "laws/paper/templates/ctrl.c"),
            values=f"{_IMPROVED_C}:template_values",
            readme=f"{_IMPROVED_C}:readme_rows",
            state_bytes=f"{_IMPROVED}:STATE_BYTES",
            # bench goals: 1536 B until issue 23's stuck-sensor fault took it to about 1.6 KB
            footprint=(1792, 64),
            # the M4F goal: the host goal of 250 (its worst 177 and ~40 %) times 1.25 (see
            # the paper's law); 247 since issue 23's stuck-sensor fault (README)
            instructions=310,
            gains=True,
            validate=f"{_IMPROVED_C}:validate",
            sequences="epid.laws.improved.checks:sequences",
            coverage="epid.laws.improved.checks:coverage",
            faults="epid.laws.improved.checks:fault_scenarios",
            phase_names=f"{_IMPROVED}:PHASES",
            phase_of="epid.laws.improved.checks:phase_of",
            action="u",
        ),
    )
}

#: The law of ``export-c``, ``simulate square``, ``demo`` and ``run`` without ``--law``.
DEFAULT_LAW = "combined"
#: The laws ``epid demo`` and ``epid run`` show side by side (closed loop, C and checks).
CHAIN_LAWS = ("combined", "paper")


def names() -> tuple[str, ...]:
    """Every law's name, the default first.

    Returns
    -------
    tuple[str, ...]
        The keys of :data:`LAWS`, in their order (``adaptive`` first).
    """
    return tuple(LAWS)


def choices_text() -> str:
    """``"adaptive, paper or improved"``.

    Returns
    -------
    str
        The law names for a message, joined by commas and a last "or".
    """
    n = names()
    return ", ".join(n[:-1]) + " or " + n[-1]


def get(name: str) -> Law:
    """The law called ``name``; a UsageError naming the choices otherwise.

    Parameters
    ----------
    name : str
        A law's name (``--law``).

    Returns
    -------
    Law
        Its registry entry.

    Raises
    ------
    UsageError
        No law has that name.
    """
    try:
        return LAWS[name]
    except (KeyError, TypeError):
        raise UsageError(f"--law {name!r}: choose {choices_text()}") from None


def law_of(params: LawParams) -> Law:
    """The law whose parameters ``params`` are (by ``params.law``).

    Parameters
    ----------
    params : LawParams
        A law's parameter dataclass; one without a ``law`` field is the paper's.

    Returns
    -------
    Law
        Its registry entry.

    Raises
    ------
    UsageError
        ``params.law`` names no law.
    """
    return get(getattr(params, "law", "paper"))


def make_params(law: str, project: Project, loaded: bool, **overrides: Any) -> LawParams:
    """The parameters of law ``law`` for ``project`` (:meth:`Law.make_params`).

    Parameters
    ----------
    law : str
        The law's name.
    project : Project
        The identified drive (SI values).
    loaded : bool
        The loaded case (m = m_p + m_L) rather than the unloaded one.
    **overrides : Any
        Fields that replace the project's values (each in the field's unit).

    Returns
    -------
    LawParams
        The law's parameter dataclass, completed by its prior when the law has one (and
        ``overrides`` gives no ``prior``).

    Raises
    ------
    UsageError
        An unknown law, or a value given in ``overrides`` that the law refuses.
    DataError
        Without overrides: a project value the law refuses (naming the file).
    """
    return get(law).make_params(project, loaded, **overrides)
