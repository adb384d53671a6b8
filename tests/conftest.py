"""Shared test set-up: the hypothesis profile, and the shipped project and logs as fixtures.

Hypothesis runs without a deadline and without the too-slow health check: the suite runs
on 2 shared cores, often beside another test process (pytest-xdist), where a generated
case may take longer than hypothesis' 200 ms default; the properties are what is judged,
not the speed (speed targets live in bench/).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "epid", deadline=None, suppress_health_check=[HealthCheck.too_slow]
)  # fmt: skip
settings.load_profile("epid")

#: The long profile: tests marked ``long`` run only with EPID_LONG=1 (``.ci/run`` runs them
#: after the README's command): the rig-family floor, the fuzz harness's chain cases, the
#: walk of every key's range ends, the bench's instruction count. Without it they are
#: deselected (pytest says how many), so the README's command stays within 5 minutes.
LONG = os.environ.get("EPID_LONG") == "1"


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "long: the long profile, run with EPID_LONG=1 (README, Development)"
    )


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if LONG:
        return
    drop = [it for it in items if it.get_closest_marker("long")]
    if drop:
        config.hook.pytest_deselected(items=drop)
        items[:] = [it for it in items if not it.get_closest_marker("long")]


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
