"""A run that reads right: ``summary.json``, the last lines of ``gacar train`` and
``finish_time.png`` tell the training roads (cars live out the lifetime schedule) and the
validation roads (driven to the end) apart, and none contradicts another."""

from __future__ import annotations

import json
from contextlib import contextmanager

import numpy as np
import pytest

from gacar import charts
from gacar.cli import main
from gacar.figures import new_figure
from gacar.runs.folder import LATER_KEYS, describe_run
from gacar.runs.load import load_run

#: Trains runs: left out of the fast loop, pytest -m "not slow".
pytestmark = pytest.mark.slow

#: The default run, cut to 14 generations: its cars never outlive a 20-tile training road
#: (30 s of life, about 50 s of road), while its validated car completes every validation
#: road from generation 11 on.
NO_TRAINING_FINISH = ["--generations", "14"]
#: Five-tile roads: a car finishes a training road within 6 generations.
TRAINING_FINISH = ["--generations", "6", "--roads", "5", "--candidates", "100"]


def _train(tmp_path, capsys, args):
    """The run folder of ``gacar train --quiet ARGS``, its summary and printed lines."""
    assert main(["train", "--quiet", "--out", str(tmp_path), *args]) == 0
    lines = capsys.readouterr().out.splitlines()
    return load_run(tmp_path), json.loads((tmp_path / "summary.json").read_text()), lines


@pytest.fixture
def drawn(monkeypatch):
    """Every figure the charts draw, kept by file name besides being written."""
    figures = {}

    @contextmanager
    def keep(path, layout="tight", **options):
        figures[path.name] = figure = new_figure(layout=layout, **options)
        yield figure
        figure.savefig(path, format="png")

    monkeypatch.setattr(charts, "png", keep)
    return figures


def test_a_run_without_training_finishes_reports_its_validation_finishes(tmp_path, capsys, drawn):
    run, summary, lines = _train(tmp_path, capsys, NO_TRAINING_FINISH)
    stats = [g.stats for g in run.generations]
    assert all(s.finished == 0 for s in stats)  # the premise: no training finish at all
    full = [s.generation for s in stats if s.validation.completed == 1.0]
    some = [s.generation for s in stats if s.validation.completed > 0.0]
    assert full and some
    assert summary["first_completed_generation"] is None
    assert summary["first_training_finish_generation"] is None
    assert summary["min_finish_time"] is None
    assert summary["first_validation_finish_generation"] == some[0]
    assert summary["first_full_validation_generation"] == full[0]
    assert summary["validation_terrains"] == 10
    assert lines[0].startswith("14 generations in ") and lines[0].endswith(f"results in {tmp_path}")
    assert "no car finished a training road within its lifetime (30 s" in lines[1]
    assert (
        f"first one completed in generation {some[0]}, all 10 in generation {full[0]}"
        if some[0] < full[0]
        else f"all 10 first completed in generation {full[0]}"
    ) in lines[2]
    exported = run.generation("best").stats.validation
    assert f"{exported.completed:.0%} completed in {exported.finish_time:.1f} s" in lines[2]
    # The finishing-time chart is drawn, from the validation roads, and says so.
    assert (tmp_path / "finish_time.png").read_bytes()[:4] == b"\x89PNG"
    (ax,) = drawn["finish_time.png"].axes
    assert "validation" in ax.get_ylabel() and "validation roads" in ax.get_title()
    (line,) = ax.get_lines()
    validated = [(s.generation, s.validation.finish_time) for s in stats]
    finished = [(g, t) for g, t in validated if np.isfinite(t)]
    np.testing.assert_array_equal(line.get_xdata(), [g for g, _ in finished])
    np.testing.assert_array_equal(line.get_ydata(), [t for _, t in finished])


def test_a_run_with_training_finishes_charts_and_reports_those(tmp_path, capsys, drawn):
    run, summary, lines = _train(tmp_path, capsys, TRAINING_FINISH)
    stats = [g.stats for g in run.generations]
    first = next(s.generation for s in stats if s.finished > 0)
    fastest = min(s.min_finish_time for s in stats if s.finished > 0)
    assert summary["first_training_finish_generation"] == first
    assert summary["first_completed_generation"] == first  # the older name, the same fact
    assert (
        f"training roads: first finish in generation {first}, fastest {fastest:.1f} s" in (lines[1])
    )
    (ax,) = drawn["finish_time.png"].axes
    assert ax.get_ylabel() == "minimum finishing time (s)" and "training roads" in ax.get_title()
    (line,) = ax.get_lines()
    assert line.get_ydata()[0] == stats[first].min_finish_time


def test_a_summary_written_before_the_later_keys_is_kept(tmp_path, capsys):
    _, summary, _ = _train(tmp_path, capsys, TRAINING_FINISH)
    resume = ["train", "--quiet", "--resume", str(tmp_path)]  # a finished run: completes it
    older = {k: v for k, v in summary.items() if k not in LATER_KEYS}
    (tmp_path / "summary.json").write_text(json.dumps(older))
    assert main(resume) == 0
    assert "re-created" not in capsys.readouterr().out
    assert json.loads((tmp_path / "summary.json").read_text()) == older
    # A later key that disagrees with the run file is a summary of another run: rewritten.
    wrong = {**summary, "first_full_validation_generation": 99}
    (tmp_path / "summary.json").write_text(json.dumps(wrong))
    assert main(resume) == 0
    assert "summary.json (re-created from the run file)" in capsys.readouterr().out
    rewritten = json.loads((tmp_path / "summary.json").read_text())
    key = "first_full_validation_generation"
    assert rewritten[key] == summary[key] != 99


SUMMARY = {
    "first_training_finish_generation": None,
    "min_finish_time": None,
    "final_lifetime": 20.0,
    "best_fitness": 12.34,
    "best_generation": 7,
    "validation_terrains": 4,
    "first_validation_finish_generation": None,
    "first_full_validation_generation": None,
    "best_validation": None,
}


@pytest.mark.parametrize(
    ("changes", "validation_line"),
    [
        ({}, None),
        (
            {"best_validation": {"completed": 0.0, "progress": 0.125, "finish_time": None}},
            "validation roads (4, driven to the end): none completed yet; exported network "
            "(generation 7): 0% completed, 12% of the checkpoints passed on average",
        ),
        (
            {
                "first_validation_finish_generation": 3,
                "best_validation": {"completed": 0.5, "progress": 0.75, "finish_time": 41.04},
            },
            "first one completed in generation 3, not yet all 4; exported network "
            "(generation 7): 50% completed in 41.0 s on average",
        ),
        (
            {
                "first_validation_finish_generation": 3,
                "first_full_validation_generation": 5,
                "best_validation": {
                    "completed": 1.0,
                    "progress": 1.0,
                    "finish_time": 40.0,
                    "driving_score": 0.875,
                },
            },
            "first one completed in generation 3, all 4 in generation 5; exported network "
            "(generation 7): 100% completed in 40.0 s on average, driving score 0.8750",
        ),
    ],
    ids=["no-validation", "none-yet", "some", "all-with-rules"],
)
def test_describe_run_words(changes, validation_line):
    lines = describe_run({**SUMMARY, **changes})
    assert lines[0] == (
        "training roads: no car finished a training road within its lifetime "
        "(20 s in the last generation); best fitness 12.3"
    )
    if validation_line is None:
        assert len(lines) == 1
    else:
        assert len(lines) == 2 and validation_line in lines[1]


def test_no_finish_anywhere_draws_no_finish_chart(tmp_path):
    nan = np.full(3, np.nan)
    progress = charts.Progress(
        np.arange(3.0), np.ones(3), np.ones(3), np.full(3, 20.0), nan, np.zeros(3), nan,
        nan, nan, nan, nan,
    )  # fmt: skip
    assert not charts.finish_time_chart(progress, tmp_path / "finish_time.png", "gacar")
    assert not (tmp_path / "finish_time.png").exists()
