"""The shipped logs in data/ are what the simulator makes, byte for byte, and stay small."""

from pathlib import Path

import pytest

from epid.params import Project
from epid.sim.datasets import DATASETS
from epid.sim.experiments import run_experiment
from epid.sim.write import format_log

DATA = Path(__file__).resolve().parent.parent / "data"


@pytest.mark.parametrize("ds", DATASETS, ids=lambda d: d.file)
def test_data_file_regenerates_identically(ds):
    path = DATA / ds.file
    assert path.exists(), f"{path} missing: run python -m epid.sim.datasets data"
    assert path.stat().st_size < 1_000_000
    log = run_experiment(ds.experiment, Project(), loaded=ds.loaded, seed=ds.seed, **ds.options)
    assert format_log(log) == path.read_text()


def test_data_readme_lists_every_file():
    text = (DATA / "README.md").read_text()
    for ds in DATASETS:
        assert ds.file in text
