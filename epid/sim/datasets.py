"""The shipped logs in ``data/``: which experiment, seed and options made each one.

``python -m epid.sim.datasets DIR`` regenerates them; a test checks that the result is
identical, byte for byte, to the files in ``data/``.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path

from epid.params import Project


@dataclass(frozen=True)
class Dataset:
    file: str
    experiment: str
    loaded: bool = False
    seed: int = 0
    options: dict[str, float | str] = field(default_factory=dict)


DATASETS: list[Dataset] = [
    Dataset("step.csv", "step", seed=1),
    Dataset("sweep.csv", "sweep", seed=2),
    Dataset("calibration.csv", "calibration", seed=3),
    Dataset("ramp.csv", "ramp", seed=4),
    Dataset("ramp_loaded.csv", "ramp", loaded=True, seed=5),
    Dataset("friction.csv", "friction", seed=6),
]

# the closed loop (Figure 8) with the recommended law (docs/closed_loop.md)
_CLOSED_LOOP = [
    Dataset("square.csv", "square", seed=7, options={"law": "improved"}),
    Dataset("square_loaded.csv", "square", loaded=True, seed=8, options={"law": "improved"}),
]


def register_dataset(ds: Dataset) -> None:
    """Add a shipped log (closed-loop experiments add theirs)."""
    if all(d.file != ds.file for d in DATASETS):
        DATASETS.append(ds)


for _ds in _CLOSED_LOOP:
    register_dataset(_ds)


def generate(out_dir: Path, project: Project | None = None) -> list[Path]:
    """Write every dataset into ``out_dir`` (existing files are replaced)."""
    from epid.sim.experiments import run_experiment
    from epid.sim.write import write_log

    project = project or Project()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for ds in DATASETS:
        log = run_experiment(ds.experiment, project, loaded=ds.loaded, seed=ds.seed, **ds.options)
        paths.append(write_log(log, out_dir / ds.file))
    return paths


if __name__ == "__main__":  # pragma: no cover
    for p in generate(Path(sys.argv[1] if len(sys.argv) > 1 else "data")):
        print(p, p.stat().st_size, "bytes")
