"""``gacar test --baseline hand|planner|both``: the planner's column, the roads' limit
rows and ratios in the table and in --json, and one line without CasADi."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

import gacar
from gacar.cli import main

pytest.importorskip("casadi")

TERRAINS = ["--terrains", "3", "--roads", "5", "--candidates", "100", "--seed", "2"]


@pytest.fixture(scope="module")
def network(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A network that drives straight on: it crashes on every road that turns."""
    genome = np.zeros(47, np.float32)
    genome[-2] = 1.0
    path = tmp_path_factory.mktemp("network") / "straight.json"
    gacar.save_network(path, genome, (6, 5, 2), {})
    return path


def test_both_baselines_and_the_limits_are_in_the_table_and_the_json(network, capsys):
    assert main(["test", str(network), *TERRAINS, "--baseline", "both", "--json"]) == 0
    document = json.loads(capsys.readouterr().out)
    limit = document["limit"]
    assert [row["seed"] for row in limit["per_terrain"]] == [
        row["seed"] for row in document["per_terrain"]
    ]
    for key in ("baseline", "planner"):
        part = document[key]
        for row, bounds in zip(part["per_terrain"], limit["per_terrain"], strict=True):
            assert row["completed"]
            assert bounds["lower_bound"] <= row["finish_time"]
            assert row["over_reference"] == pytest.approx(row["finish_time"] / bounds["reference"])
    assert document["planner"]["mean_over_reference"] < document["baseline"]["mean_over_reference"]
    assert main(["test", str(network), *TERRAINS, "--baseline", "both"]) == 0
    table = capsys.readouterr().out
    for row in ("over reference", "lower bound", "reference", "planner"):
        assert row in table


def test_without_casadi_the_planner_is_one_line_and_the_rest_still_works(
    network, capsys, monkeypatch
):
    monkeypatch.setitem(sys.modules, "casadi", None)
    assert main(["test", str(network), *TERRAINS, "--baseline", "planner"]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and 'pip install "gacar[optimal]"' in error
    assert main(["test", str(network), *TERRAINS, "--json"]) == 0
    document = json.loads(capsys.readouterr().out)
    assert "baseline" in document and "planner" not in document and "limit" not in document


def test_the_planner_refuses_roads_with_rules(network, capsys):
    assert main(["test", str(network), *TERRAINS, "--baseline", "planner", "--rules"]) == 2
    assert "without rules" in capsys.readouterr().err
