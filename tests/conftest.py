"""Shared test set-up: the hypothesis profile, and the shipped project and logs as fixtures.

Hypothesis runs without a deadline and without the too-slow health check: the suite runs
on 2 shared cores, often beside another test process (pytest-xdist), where a generated
case may take longer than hypothesis' 200 ms default; the properties are what is judged,
not the speed (speed targets live in bench/).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "epid", deadline=None, suppress_health_check=[HealthCheck.too_slow]
)  # fmt: skip
settings.load_profile("epid")

#: The shipped logs (data/README.md says how they were made).
DATA = Path(__file__).resolve().parent.parent / "data"


@pytest.fixture(scope="session")
def data_dir() -> Path:
    """The folder of the shipped logs (step.csv, ramp.csv, ... and their README)."""
    return DATA


@pytest.fixture
def paper_project():
    """The paper's project (Table 1 and the identified values), fresh for each test."""
    from epid.params import Project

    return Project()
