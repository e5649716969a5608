"""Shared test set-up: the tests folder importable (small_runs, mutations, tracks), the
small recorded run several modules read (made once a session), and the small recorded
CMA-ES and NEAT runs several modules tamper with."""

import sys
from dataclasses import replace
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from small_runs import CMAES, NEAT, RECORDED_RUN, record

from gacar.cli import main


@pytest.fixture(scope="session")
def small_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The run folder of ``gacar train`` with :data:`small_runs.RECORDED_RUN`, made once
    a session and shared by every module that reads it: a test that changes it (or
    writes into it) works on a copy."""
    folder = tmp_path_factory.mktemp("small-run") / "run"
    assert main([*RECORDED_RUN, "--out", str(folder)]) == 0
    return folder


@pytest.fixture(scope="module")
def cmaes_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 2-generation CMA-ES run file of the small settings, made once per module."""
    path = tmp_path_factory.mktemp("cmaes") / "run.msgpack"
    record(replace(CMAES, generations=2), path)
    return path


@pytest.fixture(scope="module")
def neat_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 2-generation NEAT run file of the small settings, made once per module."""
    path = tmp_path_factory.mktemp("neat") / "run.msgpack"
    record(replace(NEAT, generations=2), path)
    return path
