r"""The chain on each rig of the family, exactly as a user runs it: logs -> identified project.

For a rig of :mod:`epid.rigs.family` the simulator writes the logs a user would record on it,
as CSV files like ``epid simulate`` writes them (:func:`epid.sim.write.write_log`), and the
identification commands run on those files through the functions the CLI's ``--save``
runs (:mod:`epid.workflow`, :func:`epid.tuning.tune`, ``Project.updated``). The user
weighed the masses: the project starts from the defaults with only ``[plant] m_p, m_L``
set to the rig's truth; every other value comes from identification or stays the default
(k_f, F_c, v_s, delta: a user without a load cell does not run ``epid friction``).

Steps, in the order of their dependencies (each reads what the ones before it saved):

1. ``epid hysteresis sweep.csv --save``        -> ``[valve]`` (fit-step and breakaway read it)
2. ``epid fit-step step.csv --save``           -> ``[pressure]`` T_p, K_p
3. ``epid breakaway ramp.csv --save``          -> ``[friction.unloaded]`` F_s, u_co
4. ``epid breakaway ramp_loaded.csv --loaded --save`` -> ``[friction.loaded]`` F_s, u_co
5. ``epid tune --save``, ``epid tune --loaded --save`` -> ``[controller.*]``

The logs are ``epid simulate``'s experiments with its defaults, adapted only where a user
would adapt them to the rig, and each adaptation is recorded in the rig's notes:

- **step**: the paper's staircase 1.2 ... 3.1 V is used when it lies inside the valve's
  usable range that ``hysteresis`` identified; otherwise it is mapped linearly onto
  ``u_lo + 0.1 V .. u_hi - 0.07 V`` (the paper's own margins inside 1.1-3.2 V), since a
  step into the dead zone or the saturation is not a first-order lag.
- **ramp**: the experiment's opposite-valve command (0 V unloaded, 1.11 V loaded, which
  reproduces the paper's loaded pair) is used when the ramp breaks away both ways; when
  it does not (the slider does not move, the valve at 5 V: the 1.11 V back pressure on a
  weak valve), the ramp is run again with the opposite valve vented, as a user would.

Failures are outcomes, not hidden: an :class:`~epid.errors.EpidError` of any step ends that
rig's chain, and :class:`Identified` records the step and the message; nothing is worked
around. (Before F_c defaulted to 0.7 F_s, ``breakaway --save`` was refused on the 19 of 100
validation rigs whose F_s lies below the old absolute default of 24.5 N.) Warnings
(:class:`~epid.errors.EpidWarning`) are recorded in the notes.

Cache. :func:`identify_rig` keeps each rig's identified project as TOML (and its notes as
JSON) in a cache folder, keyed by the rig's seed and a hash of the rig's truths and of the
source of every module that makes the identified project (:func:`chain_hash`), so
evaluating a law again costs only the closed loop, and a change of the identification
code or the generator identifies again.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

from epid.errors import EpidError, EpidWarning
from epid.params import Project
from epid.projectfile import load_project, save_project
from epid.rigs.family import Rig, noise_seed

__all__ = ["CHAIN_SOURCES", "Identified", "chain_hash", "identify_rig", "user_project"]

#: the sources that make an identified project, as module paths relative to the ``epid``
#: package: ``NAME`` is ``NAME.py`` or, for a package, every .py file under ``NAME/``;
#: hashed into the cache key; the law's modules are not among them
CHAIN_SOURCES = (
    "rigs/identify", "rigs/family", "sim", "identify", "workflow", "tuning",
    "params", "projectfile", "valve", "logs", "errors",
)  # fmt: skip
#: files under those folders that no identification reads (the reach prediction reads the
#: identified project): editing them keeps the cache
CHAIN_EXCLUDE = ("sim/reach.py",)

#: the paper's staircase of the step experiment, and its margins inside 1.1-3.2 V
PAPER_STAIRCASE = (1.2, 3.1)
STEP_MARGINS = (0.1, 0.07)


@dataclass(frozen=True)
class Identified:
    """One rig's identification outcome.

    seed : int            the rig's seed
    project : Project | None  the identified user project (None when a step failed)
    failed_step : str     the step that failed ("" when none did)
    error : str           its message
    notes : tuple[str, ...]  adaptations and warnings, in order
    seconds : float, s    wall time of the chain (0 when read from the cache)
    cached : bool         read from the cache
    """

    seed: int
    project: Project | None
    failed_step: str = ""
    error: str = ""
    notes: tuple[str, ...] = ()
    seconds: float = 0.0
    cached: bool = False

    @property
    def ok(self) -> bool:
        return self.project is not None

    def to_dict(self) -> dict:
        return {
            "seed": self.seed,
            "ok": self.ok,
            "failed_step": self.failed_step,
            "error": self.error,
            "notes": list(self.notes),
            "seconds": self.seconds,
        }

    @staticmethod
    def units() -> dict[str, str]:
        return {"seed": "1", "seconds": "s"}


# ------------------------------------------------------------------------------ cache


def chain_hash(rig: Rig) -> str:
    """12 hex digits: the rig's truths and the source files of :data:`CHAIN_SOURCES`.

    Parameters
    ----------
    rig : Rig
        The rig whose truths (all fields, SI) enter the hash.

    Returns
    -------
    str
        The first 12 hex digits of the SHA-256 over the truths and the source files (their
        paths and bytes, :data:`CHAIN_EXCLUDE` left out): the key of the rig's cache entry.
    """
    root = Path(__file__).resolve().parent.parent  # the epid package
    h = hashlib.sha256(json.dumps(rig.to_dict(), sort_keys=True).encode())
    for name in CHAIN_SOURCES:
        for f in _source_files(root, name):
            if f.relative_to(root).as_posix() in CHAIN_EXCLUDE:
                continue
            h.update(f.relative_to(root).as_posix().encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:12]


def _source_files(root: Path, name: str) -> list[Path]:
    """The files of module ``name`` (``rigs/identify``, ``logs``) under ``root``: the module,
    or every .py file of the package; a name that is neither is a bug (FileNotFoundError),
    so a moved module cannot silently drop out of the key."""
    module, package = root / f"{name}.py", root / name
    if module.is_file():
        return [module]
    if package.is_dir():
        return sorted(package.rglob("*.py"))
    raise FileNotFoundError(f"CHAIN_SOURCES: no module or package epid/{name}")


def _cache_paths(cache: Path, rig: Rig) -> tuple[Path, Path]:
    stem = f"rig-{rig.seed}-{chain_hash(rig)}"
    return cache / f"{stem}.toml", cache / f"{stem}.json"


def _read_cache(cache: Path, rig: Rig) -> Identified | None:
    toml, meta = _cache_paths(cache, rig)
    if not meta.exists():
        return None
    d = json.loads(meta.read_text(encoding="utf-8"))
    project = load_project(toml, allow_missing=False) if d["ok"] else None
    return Identified(rig.seed, project, d["failed_step"], d["error"], tuple(d["notes"]),
                      0.0, cached=True)  # fmt: skip


def _write_cache(cache: Path, rig: Rig, ident: Identified) -> None:
    cache.mkdir(parents=True, exist_ok=True)
    toml, meta = _cache_paths(cache, rig)
    if ident.project is not None:
        save_project(ident.project, toml)
    tmp = meta.with_name(f"{meta.name}.{os.getpid()}.tmp")  # two processes may write it
    tmp.write_text(json.dumps(ident.to_dict(), indent=1), encoding="utf-8")
    tmp.replace(meta)


# ------------------------------------------------------------------------------ the chain


def user_project(rig: Rig) -> Project:
    """The project a user starts from: the defaults, with the masses they weighed.

    Parameters
    ----------
    rig : Rig
        The rig; only its masses ``m_p`` and ``m_L`` (kg) are taken.

    Returns
    -------
    Project
        The default project with ``[plant] m_p`` and ``m_L`` set to the rig's.
    """
    p = Project()
    p = p.updated("plant", {"m_p": rig.m_p, "m_L": rig.m_L}, source="weighed by the user")
    return p


def _simulate(rig: Rig, name: str, path: Path, loaded: bool = False, **options: float) -> dict:
    """Run ``epid simulate NAME`` on the rig's truth and write the CSV; returns the truth."""
    from epid.sim.experiments import EXPERIMENTS
    from epid.sim.write import write_log

    key = f"{name}_loaded" if loaded else name
    cfg = rig.config(seed=noise_seed(rig.seed, key))
    exp = EXPERIMENTS[name]
    log = exp.run(rig.project(), loaded, cfg, **options)
    write_log(log, path)
    return log.truth


def _step_range(project: Project) -> tuple[float, float] | None:
    """The staircase's (low, high) level for this valve, None for the paper's own."""
    lo, hi = project.valve.u_lo, project.valve.u_hi
    if lo <= PAPER_STAIRCASE[0] and PAPER_STAIRCASE[1] <= hi:
        return None
    return lo + STEP_MARGINS[0], hi - STEP_MARGINS[1]


class _Chain:
    """The state of one rig's chain: the project so far, the notes, the log folder."""

    def __init__(self, rig: Rig, logs: Path) -> None:
        self.rig, self.logs = rig, logs
        self.project = user_project(rig)
        self.notes: list[str] = []
        self.step = ""

    def save(self, updates: dict[str, dict[str, float]], source: str) -> None:
        from epid.workflow import apply_updates

        self.project = apply_updates(self.project, updates, source)

    def hysteresis(self) -> None:
        from epid.workflow import hysteresis_file, hysteresis_updates

        path = self.logs / "sweep.csv"
        _simulate(self.rig, "sweep", path)
        run = hysteresis_file(path, self.project)
        self.save(hysteresis_updates(run), f"epid hysteresis {path.name}")

    def fit_step(self) -> None:
        from epid.workflow import fit_step_file, step_updates

        path = self.logs / "step.csv"
        rng = _step_range(self.project)
        if rng is None:
            _simulate(self.rig, "step", path)
        else:
            _simulate(self.rig, "step", path, u_lo=rng[0], u_hi=rng[1])
            self.notes.append(
                f"adapted: step staircase {rng[0]:.2f} .. {rng[1]:.2f} V (the paper's 1.2 .. "
                f"3.1 V leaves the identified usable range {self.project.valve.u_lo:.2f} .. "
                f"{self.project.valve.u_hi:.2f} V)"
            )
        run = fit_step_file(path, self.project, require_pressure=True)
        self.save(step_updates(run), f"epid fit-step {path.name}")

    def breakaway(self, loaded: bool) -> None:
        from epid.workflow import breakaway_file, breakaway_updates

        name = "ramp_loaded.csv" if loaded else "ramp.csv"
        path = self.logs / name
        truth = _simulate(self.rig, "ramp", path, loaded=loaded)
        if len(truth["events"]) < 2:
            _simulate(self.rig, "ramp", path, loaded=loaded, u_hold=0.0)
            self.notes.append(
                f"adapted: {name} again with the opposite valve vented (at "
                f"{truth['u_hold']:g} V it broke away {len(truth['events'])} of 2 ways)"
            )
        run = breakaway_file(path, self.project)
        updates = breakaway_updates(run, loaded)
        self.save(updates, f"epid breakaway {name}{' --loaded' if loaded else ''} (u_static)")

    def tune(self, loaded: bool) -> None:
        from epid.tuning import default_design

        t, _ = default_design(self.project, loaded)  # as `epid tune --save`: the exported design
        values = {k: getattr(t, k) for k in ("K_R", "T_1", "T_D", "D2", "D3", "D4")}
        section = "controller.loaded" if loaded else "controller.unloaded"
        self.project = self.project.updated(
            section, values, source=f"epid tune{' --loaded' if loaded else ''}"
        )

    def run(self) -> None:
        steps = (
            ("hysteresis", self.hysteresis),
            ("fit-step", self.fit_step),
            ("breakaway", lambda: self.breakaway(False)),
            ("breakaway --loaded", lambda: self.breakaway(True)),
            ("tune", lambda: self.tune(False)),
            ("tune --loaded", lambda: self.tune(True)),
        )
        for name, func in steps:
            self.step = name
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", EpidWarning)
                func()
            for w in caught:
                if issubclass(w.category, EpidWarning):
                    self.notes.append(f"warning ({name}): {w.message}")


def identify_rig(rig: Rig, cache: Path | None = None, logs: Path | None = None) -> Identified:
    """Run the chain of the module docstring on one rig.

    Parameters
    ----------
    rig : Rig
        The rig (its truths make the logs; only m_p and m_L reach the project directly).
    cache : Path | None
        Folder of identified projects (read when the key matches, written otherwise).
    logs : Path | None
        Folder to keep the rig's CSV logs in (default: a temporary folder, removed).

    Returns
    -------
    Identified
        The identified project, or the step that failed and its message.
    """
    if cache is not None:
        hit = _read_cache(Path(cache), rig)
        if hit is not None:
            return hit
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix=f"epid-rig{rig.seed}-") as tmp:
        folder = Path(logs) if logs is not None else Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        chain = _Chain(rig, folder)
        try:
            chain.run()
            ident = Identified(rig.seed, chain.project, notes=tuple(chain.notes))
        except EpidError as exc:
            ident = Identified(rig.seed, None, chain.step, str(exc), tuple(chain.notes))
    ident = dataclasses.replace(ident, seconds=time.perf_counter() - t0)
    if cache is not None:
        _write_cache(Path(cache), rig, ident)
    return ident
