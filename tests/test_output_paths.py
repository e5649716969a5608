"""No command writes over what it did not make (:mod:`gacar.outputs`).

Every command that writes a file is given each kind of path it must refuse: the run file,
a symlink to it, the network file, a file of the run it does not own, a file being
written (locked), a file of another kind, an existing file of its own kind without
``--force``. Each is refused before any work, in one stderr line with exit code 2, and
the file is byte-identical afterwards; ``--force`` and a command's own default outputs in
its run's folder are written.
"""

from __future__ import annotations

import fcntl
import re
import shutil
from pathlib import Path

import pytest

import gacar
from gacar import outputs
from gacar.cli import main
from gacar.commands.plot import CHARTS
from gacar.outputs import OutputRefused, check_output, identify
from gacar.runs.codec import MAGIC, RunWriter
from gacar.runs.formats import CHARTS as FORMAT_CHARTS
from gacar.runs.json_form import msgpack_to_json
from gacar.viewer import write_viewer

#: Trains runs: left out of the fast loop, pytest -m "not slow".
pytestmark = pytest.mark.slow

TRAIN = ["train", "--quiet", "--generations", "2", "--population", "12", "--roads", "5",
         "--candidates", "100", "--validation-terrains", "2"]  # fmt: skip
TERRAIN = ["terrain", "--roads", "5", "--candidates", "100"]
PNG_BYTES = b"\x89PNG\r\n\x1a\n" + b"\x00" * 16
HTML_BYTES = b"<!DOCTYPE html>\n<html><body>mine</body></html>\n"


@pytest.fixture
def run(small_run: Path, tmp_path: Path) -> Path:
    """A fresh copy of the small recorded run for one test to change."""
    return Path(shutil.copytree(small_run, tmp_path / "run", symlinks=True))


class NoWork(AssertionError):
    """A command did work before it refused its output (never caught by the CLI)."""


@pytest.fixture
def no_work(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every command's work (and reading its run, where the check comes first) fails."""

    def work(*args: object, **kwargs: object) -> None:
        raise NoWork("work started before the output was checked")

    for module, name in [
        ("gacar.commands.replay", "replay_generation"),
        ("gacar.commands.terrain", "generate_terrain"),
        ("gacar.commands.plot", "load_run"),
        ("gacar.commands.plot", "draw_run_charts"),
        ("gacar.commands.formats", "compare_formats"),
        ("gacar.commands.train", "evaluator_from_args"),
        ("gacar.commands.train", "Trainer"),
    ]:
        monkeypatch.setattr(f"{module}.{name}", work)


def refused(capsys: pytest.CaptureFixture[str], argv: list[str], *kept: Path) -> str:
    """Runs ``argv``; asserts exit 2, one error line, no traceback, ``kept`` unchanged;
    returns the line."""
    before = {path: path.read_bytes() for path in kept}
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith(f"gacar {argv[0]}: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    for path, data in before.items():
        assert path.read_bytes() == data, path
    return err


def written(capsys: pytest.CaptureFixture[str], argv: list[str]) -> None:
    assert main([str(a) for a in argv]) == 0, capsys.readouterr().err
    capsys.readouterr()


@pytest.fixture
def cases(run: Path, tmp_path: Path) -> dict[str, tuple[Path, Path, str]]:
    """Protected paths: name -> (the path given, the file that must stay, the message)."""
    link = tmp_path / "link.out"
    link.symlink_to(run / "run.msgpack")
    network = tmp_path / "network.out"  # a network file outside any run folder
    shutil.copy(run / "best_network.json", network)
    notes = tmp_path / "notes.out"
    notes.write_text("my notes\n")
    json_run = tmp_path / "run.json"
    msgpack_to_json(run, json_run)
    return {
        "run file": (run / "run.msgpack", run / "run.msgpack", "is a run file"),
        "symlink to the run file": (link, run / "run.msgpack", "a link to .* is a run file"),
        "JSON run file": (json_run, json_run, "is a run file"),
        "network file": (run / "best_network.json", run / "best_network.json", "network file"),
        "network file elsewhere": (network, network, "is a network file"),
        "the run's summary": (run / "summary.json", run / "summary.json", "belongs to the run"),
        "another kind": (notes, notes, "is a file of another kind"),
    }


CASES = [
    "run file",
    "symlink to the run file",
    "JSON run file",
    "network file",
    "network file elsewhere",
    "the run's summary",
    "another kind",
]


# --- gacar replay --html ----------------------------------------------------------------


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("force", [[], ["--force"]])
def test_replay_never_writes_over_what_it_did_not_make(run, cases, case, force, capsys, no_work):
    given, kept, message = cases[case]
    line = refused(capsys, ["replay", run, "--generation", "0", "--html", given, *force], kept)
    assert re.search(message, line), line


def test_replay_writes_over_an_html_page_only_with_force(run, tmp_path, capsys, monkeypatch):
    page = tmp_path / "page.html"
    page.write_bytes(HTML_BYTES)
    with monkeypatch.context() as patch:
        patch.setattr("gacar.commands.replay.load_run", _fail)
        line = refused(capsys, ["replay", run, "--generation", "0", "--html", page], page)
    assert "already exists; --force writes over it" in line
    written(capsys, ["replay", run, "--generation", "0", "--html", page, "--force"])
    assert page.read_bytes() != HTML_BYTES and identify(page) == outputs.HTML


def test_replay_remakes_its_own_viewers_in_its_run_folder(run, capsys):
    for _ in range(2):
        written(capsys, ["replay", run, "--generation", "0"])
    written(capsys, ["replay", run, "--generation", "0", "--html", run / "replay-0.html"])
    assert identify(run / "replay-0.html") == outputs.HTML


def test_replay_default_viewer_through_a_symlink_is_checked(run, capsys, no_work):
    (run / "replay-0.html").symlink_to(run / "run.msgpack")
    line = refused(capsys, ["replay", run, "--generation", "0"], run / "run.msgpack")
    assert "replay-0.html (a link to" in line and "is a run file" in line


def test_replay_respects_a_locked_file(run, tmp_path, capsys, no_work):
    page = tmp_path / "page.html"
    page.write_bytes(HTML_BYTES)
    with open(page, "rb") as held:
        fcntl.flock(held.fileno(), fcntl.LOCK_EX)
        argv = ["replay", run, "--generation", "0", "--html", page, "--force"]
        assert "being written by another gacar" in refused(capsys, argv, page)
    with RunWriter(run / "run.msgpack"):  # the run writer's own lock
        argv = ["replay", run, "--html", run / "run.msgpack"]
        assert "being written" in refused(capsys, argv, run / "run.msgpack")


# --- gacar terrain --png ----------------------------------------------------------------


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("force", [[], ["--force"]])
def test_terrain_never_writes_over_what_it_did_not_make(cases, case, force, capsys, no_work):
    given, kept, message = cases[case]
    line = refused(capsys, [*TERRAIN, "--png", given, *force], kept)
    assert re.search(message, line), line


def test_terrain_writes_over_a_png_only_with_force_and_never_in_a_run(run, tmp_path, capsys):
    drawing = tmp_path / "t.png"
    drawing.write_bytes(PNG_BYTES)
    line = refused(capsys, [*TERRAIN, "--png", drawing], drawing)
    assert "already exists; --force writes over it" in line
    written(capsys, [*TERRAIN, "--png", drawing, "--force"])
    assert drawing.read_bytes() != PNG_BYTES and identify(drawing) == outputs.PNG
    # A run's chart is a PNG, but the run's: refused with --force too.
    line = refused(capsys, [*TERRAIN, "--png", run / "fitness.png", "--force"], run / "fitness.png")
    assert "belongs to the run" in line
    # A new file, in a run folder too, and an empty file, hold nothing to lose.
    written(capsys, [*TERRAIN, "--png", run / "terrain.png"])
    (tmp_path / "empty.png").touch()
    written(capsys, [*TERRAIN, "--png", tmp_path / "empty.png"])


def test_terrain_refuses_folders_devices_loops_and_missing_folders(tmp_path, capsys, no_work):
    assert "is a folder" in refused(capsys, [*TERRAIN, "--png", tmp_path])
    assert "special file" in refused(capsys, [*TERRAIN, "--png", "/dev/null", "--force"])
    assert "no folder" in refused(capsys, [*TERRAIN, "--png", tmp_path / "no" / "t.png"])
    (tmp_path / "a").symlink_to(tmp_path / "b")
    (tmp_path / "b").symlink_to(tmp_path / "a")
    assert "cannot be followed" in refused(capsys, [*TERRAIN, "--png", tmp_path / "a"])
    assert "cannot be followed" in refused(capsys, ["plot", tmp_path, "--out", tmp_path / "a"])


# --- gacar plot --out, gacar formats --out ----------------------------------------------

FOLDER_COMMANDS = {
    "plot": (["plot"], list(CHARTS)),
    "formats": (["formats"], ["formats.json", *FORMAT_CHARTS.values()]),
}


@pytest.mark.parametrize("command", FOLDER_COMMANDS)
@pytest.mark.parametrize("case", CASES)
def test_plot_and_formats_out_is_never_a_file(run, cases, command, case, capsys, no_work):
    given, kept, _ = cases[case]
    args, _ = FOLDER_COMMANDS[command]
    line = refused(capsys, [*args, run, "--out", given, "--force"], kept)
    assert "not a folder" in line, line


@pytest.mark.parametrize("command", FOLDER_COMMANDS)
def test_plot_and_formats_never_write_into_another_run(run, tmp_path, command, capsys, no_work):
    other = Path(shutil.copytree(run, tmp_path / "other"))
    args, names = FOLDER_COMMANDS[command]
    for name in names:
        (other / name).write_bytes(PNG_BYTES if name.endswith(".png") else b"[]\n")
    line = refused(capsys, [*args, run, "--out", other, "--force"], *other.iterdir())
    assert f"belongs to the run in {other}" in line


@pytest.mark.parametrize("command", FOLDER_COMMANDS)
def test_plot_and_formats_write_over_their_files_only_with_force(run, tmp_path, command, capsys):
    args, names = FOLDER_COMMANDS[command]
    options = ["--repeats", "1"] if command == "formats" else []
    out = tmp_path / "charts"
    written(capsys, [*args, run, "--out", out, *options])
    kept = [out / name for name in names if (out / name).exists()]
    assert kept
    line = refused(capsys, [*args, run, "--out", out, *options], *kept)
    assert "already exists; --force writes over it" in line
    written(capsys, [*args, run, "--out", out, "--force", *options])


@pytest.mark.parametrize("command", FOLDER_COMMANDS)
def test_plot_and_formats_remake_their_files_in_the_run_folder(run, command, capsys):
    args, _ = FOLDER_COMMANDS[command]
    options = ["--repeats", "1"] if command == "formats" else []
    for _ in range(2):
        written(capsys, [*args, run, *options])
        written(capsys, [*args, run, "--out", run, *options])


def test_plot_checks_its_own_charts_through_symlinks(run, capsys, no_work):
    (run / "fitness.png").unlink()
    (run / "fitness.png").symlink_to(run / "summary.json")
    line = refused(capsys, ["plot", run], run / "summary.json")
    assert "fitness.png (a link to" in line and "belongs to the run" in line
    (run / "lifetime.png").write_text("not a chart\n")
    (run / "fitness.png").unlink()
    line = refused(capsys, ["plot", run], run / "lifetime.png")
    assert "is a file of another kind, not a PNG image" in line


# --- gacar train --out ------------------------------------------------------------------


@pytest.mark.parametrize("case", CASES)
def test_train_out_is_never_a_file(cases, case, capsys, no_work):
    given, kept, _ = cases[case]
    assert "not a folder" in refused(capsys, [*TRAIN, "--out", given], kept)


def test_train_checks_the_files_it_writes_into_its_folder(run, tmp_path, capsys, no_work):
    out = tmp_path / "new"
    out.mkdir()
    (out / "summary.json").symlink_to(run / "run.msgpack")
    line = refused(capsys, [*TRAIN, "--out", out], run / "run.msgpack")
    assert "summary.json (a link to" in line and "is a run file" in line
    # A folder holding a run is continued with --resume, never trained over.
    kept = list(run.iterdir())
    assert "already holds a run" in refused(capsys, [*TRAIN, "--out", run], *kept)


# --- the library's writers --------------------------------------------------------------


def test_save_network_and_write_viewer_never_write_over_a_run(run, tmp_path):
    network = gacar.load_network(run / "best_network.json")
    link = tmp_path / "link.json"
    link.symlink_to(run / "run.msgpack")
    raw = (run / "run.msgpack").read_bytes()
    for path in (run / "run.msgpack", link):
        with pytest.raises(OutputRefused, match="is a run file"):
            gacar.save_network(path, network.genome, network.layers, rays=network.rays)
        with pytest.raises(OutputRefused, match="is a run file"):
            write_viewer(path, {})
    with pytest.raises(OutputRefused, match="is a network file"):
        write_viewer(run / "best_network.json", {})
    assert (run / "run.msgpack").read_bytes() == raw
    # A network file is saved again at will.
    gacar.save_network(
        run / "best_network.json", network.genome, network.layers, {"x": 1}, network.rays
    )
    assert gacar.load_network(run / "best_network.json").meta == {"x": 1}


# --- telling kinds ----------------------------------------------------------------------


def test_kinds_are_told_by_content(run, tmp_path):
    def kind(data: bytes, name: str = "file.bin") -> str:
        path = tmp_path / name
        path.write_bytes(data)
        return identify(path)

    assert identify(tmp_path / "missing") == outputs.NOTHING
    assert identify(tmp_path) == outputs.FOLDER
    assert kind(b"") == outputs.EMPTY
    assert kind(MAGIC[:3]) == kind(MAGIC + b"\x00") == outputs.RUN
    assert kind(PNG_BYTES, "x.html") == outputs.PNG
    assert kind(b"\xef\xbb\xbf  <!-- hi -->\n<HTML lang=en>", "x.png") == outputs.HTML
    assert kind(b'{"meta": {"format": "x"}, "format": "gacar-network"}') == outputs.NETWORK
    assert kind(b'{"format": "gacar-run-json"}') == outputs.RUN
    assert kind(b'{"format": "MessagePack"}') == kind(b"[1]") == outputs.JSON
    assert kind(b"{not json") == outputs.JSON
    assert kind(b"hello") == outputs.OTHER
    assert identify(run / "best_network.json") == outputs.NETWORK
    with pytest.raises(ValueError, match="kind must be one of"):
        check_output(tmp_path / "x", outputs.RUN)


def _fail(*args: object) -> None:
    raise NoWork("the run was read before the output was checked")
