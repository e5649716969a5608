"""Every code block of the README and the docs site works, so the docs cannot drift.

- ``python`` blocks run: each page's blocks in order in one namespace, in a fresh
  folder. A page whose blocks train (``gacar.train``, ``Trainer``) is ``slow``.
- ``bash`` blocks: each ``gacar ...`` command is parsed by gacar's own argument parser
  (a renamed or removed option fails), each ``python SCRIPT ...`` names a script of the
  repository that takes the options given, and each ``pip install`` names extras that
  ``pyproject.toml`` has. Nothing long runs.
- ``json`` blocks of a road file (``"format": "gacar-road"``) load as one.

A block preceded by the line ``<!-- snippet: skip -->`` is left out (keep that rare).
"""

from __future__ import annotations

import ast
import importlib.util
import re
import shlex
from dataclasses import dataclass
from pathlib import Path

import pytest

import gacar
from gacar.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
SKIP = "<!-- snippet: skip -->"
SHELLS = {"bash", "sh", "shell", "console"}
#: Calls that make a page's blocks a training run (a few seconds each).
TRAINING = re.compile(r"\bgacar\.train\(|\bTrainer\(")


@dataclass(frozen=True)
class Block:
    """One fenced code block: its page, the line its code starts on, its language."""

    page: Path
    line: int
    language: str
    code: str

    @property
    def where(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def blocks(page: Path) -> list[Block]:
    """The fenced code blocks of ``page`` not marked with :data:`SKIP`."""
    found, lines = [], page.read_text(encoding="utf-8").splitlines()
    index = 0
    while index < len(lines):
        opening = re.fullmatch(r"\s*(`{3,})\s*([\w+-]*).*", lines[index])
        if opening is None:
            index += 1
            continue
        fence, language = opening.groups()
        end = next(
            (k for k in range(index + 1, len(lines)) if lines[k].strip() == fence), len(lines)
        )
        skipped = index > 0 and lines[index - 1].strip() == SKIP
        if not skipped:
            code = "\n".join(lines[index + 1 : end]) + "\n"
            found.append(Block(page, index + 2, language.lower(), code))
        index = end + 1
    return found


ALL_BLOCKS = [block for page in PAGES for block in blocks(page)]
PYTHON_PAGES = sorted({b.page for b in ALL_BLOCKS if b.language == "python"})


def _page_param(page: Path) -> object:
    code = "".join(b.code for b in ALL_BLOCKS if b.page == page and b.language == "python")
    marks = [pytest.mark.slow] if TRAINING.search(code) else []
    return pytest.param(page, id=str(page.relative_to(ROOT)), marks=marks)


def _missing_library(code: str) -> str | None:
    """The first top-level module ``code`` imports that is not installed (an optional
    extra's library), or None."""
    for node in ast.walk(ast.parse(code)):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        else:
            continue
        for name in names:
            top = name.split(".")[0]
            if importlib.util.find_spec(top) is None:
                return top
    return None


@pytest.mark.parametrize("page", [_page_param(p) for p in PYTHON_PAGES])
def test_every_python_block_of_a_page_runs(page, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    mine = [b for b in ALL_BLOCKS if b.page == page and b.language == "python"]
    missing = _missing_library("".join(b.code for b in mine))
    if missing is not None:
        pytest.skip(f"needs {missing}, an optional extra's library")
    namespace: dict[str, object] = {"__name__": "__docs__"}
    for block in mine:
        exec(compile(block.code, block.where, "exec"), namespace)


def test_the_readme_and_the_guides_hold_python_blocks():
    names = {str(p.relative_to(ROOT)) for p in PYTHON_PAGES}
    assert {"README.md", "docs/quickstart.md", "docs/training.md"} <= names


# --- shell blocks ---------------------------------------------------------------------


def commands(block: Block) -> list[list[str]]:
    """The commands of a shell block: prompts and comments dropped, continued lines
    joined, ``a && b`` split into ``a`` and ``b``."""
    text = re.sub(r"\\\n", " ", block.code)
    found = []
    for line in text.splitlines():
        line = re.sub(r"^\s*\$\s+", "", line)
        words = shlex.split(line, comments=True)
        while words:
            cut = words.index("&&") if "&&" in words else len(words)
            found.append(words[:cut])
            words = words[cut + 1 :]
    return [c for c in found if c]


SHELL_COMMANDS = [
    (block, command)
    for block in ALL_BLOCKS
    if block.language in SHELLS
    for command in commands(block)
]


def _ids(kind: str) -> list[object]:
    return [
        pytest.param(command, id=f"{block.where} {' '.join(command)[:60]}")
        for block, command in SHELL_COMMANDS
        if command[0] == kind
    ]


@pytest.mark.parametrize("command", _ids("gacar"))
def test_every_gacar_command_of_the_docs_parses(command):
    try:
        args = build_parser().parse_args(command[1:])
    except SystemExit as exit:
        pytest.fail(f"gacar's parser refuses {' '.join(command)!r} (exit {exit.code})")
    assert args.command == command[1]


@pytest.mark.parametrize("command", _ids("python"))
def test_every_script_of_the_docs_exists_and_takes_its_options(command):
    if command[1] == "-m":
        assert importlib.util.find_spec(command[2]) is not None, command
        return
    script = ROOT / command[1]
    assert script.is_file(), f"{command[1]} is not a script of the repository"
    source = script.read_text(encoding="utf-8")
    for word in command[2:]:
        if word.startswith("--"):
            assert f'"{word.split("=")[0]}"' in source, f"{command[1]} takes no {word}"


def extras_named(command: list[str]) -> set[str]:
    """The extras a ``pip install`` command asks for (``"gacar[a,b]"``, ``".[a]"``)."""
    named: set[str] = set()
    for word in command[2:]:
        match = re.fullmatch(r"(?:gacar|\.)\[([\w,-]+)\]", word)
        if match:
            named |= set(match.group(1).split(","))
    return named


@pytest.mark.parametrize("command", [c for c in _ids("pip") if "install" in c.values[0]])
def test_every_pip_install_of_the_docs_names_extras_that_exist(command):
    tomllib = pytest.importorskip("tomllib")  # Python 3.11 and later
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    extras = set(pyproject["project"]["optional-dependencies"])
    assert extras_named(command) <= extras, command


def test_the_shell_blocks_were_found():
    kinds = {command[0] for _, command in SHELL_COMMANDS}
    assert {"gacar", "python", "pip"} <= kinds
    readme = [c for b, c in SHELL_COMMANDS if b.page.name == "README.md" and c[0] == "pip"]
    assert ["pip", "install", "."] in readme and ["pip", "install", ".[test]"] in readme


# --- json blocks ----------------------------------------------------------------------


ROAD_BLOCKS = [
    pytest.param(b, id=b.where)
    for b in ALL_BLOCKS
    if b.language == "json" and '"gacar-road"' in b.code
]


@pytest.mark.parametrize("block", ROAD_BLOCKS)
def test_every_road_file_of_the_docs_loads(block, tmp_path):
    path = tmp_path / "road.json"
    path.write_text(block.code, encoding="utf-8")
    road = gacar.load_road(path)
    assert road.has_rules and len(road.terrain.tiles) >= 2


# --- the block reader itself ----------------------------------------------------------


def test_blocks_are_read_with_their_language_and_line_and_skips_left_out(tmp_path):
    page = tmp_path / "page.md"
    page.write_text(
        "Text\n\n```python\nx = 1\n```\n\n"
        f"{SKIP}\n```python\nraise SystemExit\n```\n\n"
        "````bash\ngacar plot RUN \\\n  --force && gacar terrain  # a comment\n````\n",
        encoding="utf-8",
    )
    found = blocks(page)
    assert [(b.line, b.language, b.code) for b in found] == [
        (4, "python", "x = 1\n"),
        (13, "bash", "gacar plot RUN \\\n  --force && gacar terrain  # a comment\n"),
    ]
    assert commands(found[1]) == [["gacar", "plot", "RUN", "--force"], ["gacar", "terrain"]]
