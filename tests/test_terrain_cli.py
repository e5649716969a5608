"""The ``gacar terrain`` sub-command: stats on stdout, a PNG on request, one-line errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from gacar.cli import main

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
SMALL = ["terrain", "--seed", "3", "--roads", "12", "--straight", "0.25", "--candidates", "300"]


def test_prints_stats(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(SMALL) == 0
    out = capsys.readouterr().out
    assert "seed 3, 12 road tiles (3 straight = 25%, 9 turns)" in out
    assert "300 candidates" in out
    assert "0 overlaps" in out
    assert "finish at the road's end, checkpoint" in out and "mid-track, checkpoint" in out


def test_defaults_are_the_papers(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["terrain"]) == 0
    out = capsys.readouterr().out
    assert "20 road tiles (8 straight = 40%, 12 turns)" in out
    assert "5000 candidates" in out


def test_png_is_written(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "terrain.png"
    assert main([*SMALL, "--png", str(png)]) == 0
    assert png.read_bytes().startswith(PNG_SIGNATURE)
    assert str(png) in capsys.readouterr().out


def _one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize(
    ("option", "value", "name"),
    [
        ("--roads", "0", "roads"),
        ("--straight", "1.5", "straight_ratio"),
        ("--candidates", "0", "candidates"),
        ("--seed", "-2", "seed"),
    ],
)
def test_bad_value_exits_2_with_one_line(
    option: str, value: str, name: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["terrain", option, value]) == 2
    assert name in _one_error_line(capsys.readouterr().err)


def test_no_free_candidate_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["terrain", "--roads", "300", "--candidates", "1"]) == 2
    assert "free of overlaps" in _one_error_line(capsys.readouterr().err)


def test_unwritable_png_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*SMALL, "--png", str(tmp_path / "missing" / "t.png")]) == 2
    _one_error_line(capsys.readouterr().err)


@pytest.mark.parametrize(
    "argv",
    [
        ["terrain", "--roads", "many"],
        ["terrain", "--straight", "forty"],
        ["terrain", "--bogus"],
        ["terrain", "--png"],
    ],
)
def test_bad_option_exits_2_with_one_line(
    argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    assert "error" in _one_error_line(capsys.readouterr().err)
