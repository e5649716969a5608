"""Bounds everywhere, the same in the API as in the CLI (issue 24, round two, classes 7-9).

Every path read must be a regular file: a FIFO, a device or a folder given as a run, a
network file or found under ``--out`` is refused at once, never waited on. The API keeps
the CLI's caps: threads, rails per track, cars per batch (and vector-env sizes), render
sizes, start noise, the size of a network ``gacar test`` drives; each is a ``ValueError``
naming the value and the cap. An error is one line, whatever warnings came before it.
A run folder completes itself: ``gacar plot`` and ``gacar train --resume`` write a
missing summary and best network again from the run file.

Whatever could hang runs in a fresh interpreter under a timeout, so that a regression
fails the test instead of stopping the session.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from small_runs import RECORDED_GENERATIONS

import gacar
from gacar import simulator
from gacar.batch import MAX_CARS, MAX_HEADING_NOISE, MAX_POSITION_NOISE, BatchSim
from gacar.cli import main
from gacar.envs.render import MAX_RENDER_SIZE
from gacar.errors import GacarWarning
from gacar.evaluators import LocalEvaluator
from gacar.inputs import InputRefused, check_input, read_input
from gacar.network_file import MAX_GENOME, NetworkFileError, load_network, save_network
from gacar.runs.codec import RunFileError, RunWriter, holds_run, scan
from gacar.runs.load import MAX_THREADS, load_run
from gacar.simulator import MAX_RAILS, Simulator, evaluate_panel

#: Trains runs and starts gacar in subprocesses: left out of the fast loop, pytest -m "not slow".
pytestmark = pytest.mark.slow

needs_fifo = pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")

#: What any refused input may cost a command, at most; a hang is killed at the timeout.
MAX_SECONDS = 10.0
TIMEOUT = 60.0
SMALL = ["--population", "12", "--roads", "5", "--candidates", "100", "--validation-terrains", "2"]


class Outcome:
    def __init__(self, code: int, out: str, err: str, seconds: float) -> None:
        self.code, self.out, self.err, self.seconds = code, out, err, seconds

    def __repr__(self) -> str:
        return f"Outcome({self.code}, {self.out!r}, {self.err!r}, {self.seconds:.1f} s)"

    def one_error_line(self, command: str) -> str:
        lines = self.err.strip().splitlines()
        assert self.code == 2, self
        assert len(lines) == 1 and lines[0].startswith(f"gacar {command}: error: "), self
        assert "Traceback" not in self.err, self
        assert self.seconds < MAX_SECONDS, self
        return lines[0]


def cli(*args: object, cwd: Path | None = None) -> Outcome:
    """``gacar ARGS`` in a fresh interpreter, killed after :data:`TIMEOUT` seconds."""
    began = time.monotonic()
    try:
        done = subprocess.run(
            [sys.executable, "-m", "gacar.cli", *map(str, args)],
            capture_output=True, text=True, timeout=TIMEOUT, cwd=cwd, stdin=subprocess.DEVNULL,
        )  # fmt: skip
    except subprocess.TimeoutExpired:
        pytest.fail(f"gacar {' '.join(map(str, args))} hung (killed after {TIMEOUT:g} s)")
    return Outcome(done.returncode, done.stdout, done.stderr, time.monotonic() - began)


def python(code: str) -> str:
    """Runs ``code`` in a fresh interpreter under the timeout; its stdout."""
    try:
        done = subprocess.run(
            [sys.executable, "-c", textwrap.dedent(code)],
            capture_output=True, text=True, timeout=TIMEOUT, stdin=subprocess.DEVNULL,
        )  # fmt: skip
    except subprocess.TimeoutExpired:
        pytest.fail(f"hung (killed after {TIMEOUT:g} s):\n{code}")
    assert done.returncode == 0, done.stderr
    return done.stdout


@pytest.fixture(scope="module")
def track() -> gacar.Track:
    return gacar.generate_terrain(seed=1, roads=5, candidates=100).track()


# --- every path read is a regular file ---------------------------------------------------


@needs_fifo
def test_a_fifo_a_device_or_a_folder_given_to_read_is_refused_at_once(tmp_path, small_run):
    fifo_run = tmp_path / "fifo run"
    fifo_run.mkdir()
    os.mkfifo(fifo_run / "run.msgpack")
    os.mkfifo(tmp_path / "net.json")
    (tmp_path / "folder.json").mkdir()
    out = tmp_path / "out"
    out.mkdir()
    os.mkfifo(out / "run.msgpack")
    cases = [
        ("test", fifo_run, ["test", fifo_run, "--terrains", "1", "--no-baseline"]),
        ("test", fifo_run, ["test", fifo_run / "run.msgpack", "--terrains", "1"]),
        ("plot", fifo_run, ["plot", fifo_run]),
        ("replay", fifo_run, ["replay", fifo_run]),
        ("formats", fifo_run, ["formats", fifo_run]),
        ("train", fifo_run, ["train", "--quiet", "--resume", fifo_run]),
        ("train", out, ["train", "--quiet", "--generations", "1", *SMALL, "--out", out]),
        ("test", tmp_path / "net.json", ["test", tmp_path / "net.json"]),
        ("test", "/dev/zero", ["test", "/dev/zero"]),
        ("plot", "/dev/null", ["plot", "/dev/null"]),
    ]
    for command, source, args in cases:
        line = cli(*args).one_error_line(command)
        assert str(source) in line and "a special file (a device, a pipe)" in line, line
    line = cli("test", tmp_path / "folder.json").one_error_line("test")
    assert "folder.json: a folder, not a network file" in line
    assert not (tmp_path / "fifo run" / "summary.json").exists()


@needs_fifo
def test_the_readers_refuse_a_fifo_in_the_api(tmp_path):
    out = python(f"""
        import os
        from pathlib import Path
        from gacar.runs.codec import RunFileError, holds_run, scan, RunWriter
        from gacar.runs.load import load_run
        from gacar.network_file import NetworkFileError, load_network
        from gacar.inputs import InputRefused, read_input
        fifo = Path({str(tmp_path)!r}) / "fifo"
        os.mkfifo(fifo)
        calls = [lambda: load_run(fifo), lambda: scan(fifo), lambda: holds_run(fifo),
                 lambda: RunWriter.locking(fifo), lambda: load_network(fifo),
                 lambda: read_input(fifo, "NEAT config")]
        for call in calls:
            try:
                call()
            except (RunFileError, NetworkFileError, InputRefused) as exc:
                print(type(exc).__name__, exc)
    """)
    lines = out.splitlines()
    assert len(lines) == 6
    assert all("a special file (a device, a pipe), not a" in line for line in lines), out
    assert lines[-1].startswith("InputRefused") and lines[-1].endswith("not a NEAT config")


def test_check_input_names_what_is_missing_and_reads_within_its_cap(tmp_path):
    with pytest.raises(InputRefused, match="nowhere: no such run file"):
        check_input(tmp_path / "nowhere", "run file")
    with pytest.raises(InputRefused, match="a folder, not a network file"):
        check_input(tmp_path, "network file")
    big = tmp_path / "big.ini"
    big.write_bytes(b"x" * 101)
    with pytest.raises(InputRefused, match=r"101 bytes, larger than a NEAT config may be \(100\)"):
        read_input(big, "NEAT config", max_bytes=100)
    assert read_input(big, "NEAT config", max_bytes=101) == b"x" * 101


def test_a_regular_file_through_a_symlink_is_read(small_run, tmp_path):
    (tmp_path / "link.msgpack").symlink_to(small_run / "run.msgpack")
    assert len(load_run(tmp_path / "link.msgpack").generations) == RECORDED_GENERATIONS
    assert holds_run(tmp_path / "link.msgpack")
    (tmp_path / "net.json").symlink_to(small_run / "best_network.json")
    assert load_network(tmp_path / "net.json").layers == (10, 5, 2)  # nine rays, the speed


# --- caps of the API, as the CLI's ------------------------------------------------------


def test_threads_past_the_cap_are_a_value_error_naming_value_and_cap(track):
    sim = Simulator(track)
    genomes = np.zeros((2, sim.genome_size), np.float32)
    for threads in (MAX_THREADS + 1, 10**6, 2**70, 0, -1, True, 1.5, 10**5000):
        for call in (
            lambda t=threads: sim.evaluate(genomes, 0.1, threads=t),
            lambda t=threads: sim.drive(np.zeros((1, 5, 2), np.int8), [5], threads=t),
            lambda t=threads: evaluate_panel([sim], genomes, 0.1, threads=t),
            lambda t=threads: LocalEvaluator(t),
        ):
            with pytest.raises(
                ValueError, match=f"threads must be >= 1 and at most {MAX_THREADS}"
            ) as info:
                call()
            if threads == 2**70:
                assert str(2**70) in str(info.value)
            if threads == 10**5000:
                assert "an integer of about 5,000 digits" in str(info.value)
    assert len(sim.evaluate(genomes, 0.1, threads=MAX_THREADS)) == 2  # the cap itself runs
    with pytest.raises(ValueError, match="cpus_per_task must be a whole number from 1 to 256"):
        gacar.evaluators.RayEvaluator(cpus_per_task=10**6)


def test_a_trainer_of_2_70_threads_is_a_value_error_not_an_overflow():
    with pytest.raises(
        ValueError, match=f"threads must be >= 1 and at most {MAX_THREADS}.*{2**70}"
    ):
        config = gacar.TrainConfig(threads=2**70, generations=1, ga=gacar.config.GAConfig(12))
        gacar.Trainer(config).step()


def test_a_million_threads_never_hang_and_a_huge_batch_never_aborts():
    out = python("""
        import numpy as np, gacar, gymnasium
        track = gacar.generate_terrain(seed=1, roads=5, candidates=100).track()
        sim = gacar.Simulator(track)
        calls = [
            lambda: sim.evaluate(np.zeros((2, sim.genome_size), np.float32), threads=10**6),
            lambda: gacar.BatchSim(track, 10**7),
            lambda: gymnasium.make_vec("gacar/Track-v0", num_envs=10**7,
                                       vectorization_mode="vector_entry_point", terrain=3),
        ]
        for call in calls:
            try:
                call()
            except ValueError as exc:
                print(exc)
    """)
    threads, cars, envs = out.splitlines()
    assert f">= 1 and at most {MAX_THREADS}" in threads and "1000000" in threads
    assert f"at most {MAX_CARS:,} cars, got 10000000" in cars
    assert f"num_envs must be a whole number from 1 to {MAX_CARS:,}, got 10000000" in envs


def test_cars_and_vector_envs_past_the_cap(track):
    for n in (MAX_CARS + 1, 2**70):
        with pytest.raises(ValueError, match=f"n must be at most {MAX_CARS:,} cars, got {n}"):
            BatchSim(track, n)
    with pytest.raises(ValueError, match="n must be 1 to"):
        BatchSim(track, 0)
    from gacar.envs.vector_env import TrackVectorEnv

    for n in (MAX_CARS + 1, 0, 2.0):
        with pytest.raises(
            ValueError, match=f"num_envs must be a whole number from 1 to {MAX_CARS:,}"
        ):
            TrackVectorEnv(n, terrain=track)


def test_rails_past_the_cap_are_refused_where_a_track_is_driven(track, monkeypatch):
    rails = len(track.rails)
    monkeypatch.setattr(simulator, "MAX_RAILS", rails - 1)
    message = f"a track has at most {rails - 1:,} rails, got {rails:,}"
    with pytest.raises(ValueError, match=message):
        Simulator(track)
    with pytest.raises(ValueError, match=message):
        BatchSim(track, 1)
    from gacar.envs.track_env import TrackEnv

    with pytest.raises(ValueError, match=message):
        TrackEnv(terrain=track)
    monkeypatch.setattr(simulator, "MAX_RAILS", rails)
    Simulator(track)
    assert MAX_RAILS >= 16_000  # a road of the most tiles (1000) at 8 chords per turn


def test_rails_that_overlap_in_too_many_pairs_are_refused_before_the_map_is_built():
    # 4,500 rails through one point: every pair of their boxes overlaps (10,122,750 pairs,
    # past the cap), which rapier's broad phase would keep; one fewer rail is below it.
    def star(n: int) -> np.ndarray:
        angle = np.linspace(0.0, np.pi, n, endpoint=False)
        ends = np.stack([np.cos(angle), np.sin(angle)], axis=1) * 50.0
        return np.concatenate([-ends, ends], axis=1)

    cap = gacar._core.MAX_RAIL_OVERLAPS
    assert cap == 10_000_000
    pairs = 4500 * 4499 // 2
    line = np.array([[0.0, -60.0, 1.0, -60.0]])

    def track(rails: np.ndarray) -> gacar.Track:
        return gacar.Track(rails=rails, checkpoints=line, scores=[1.0], start=[0.0, -55.0, 0.0])

    with pytest.raises(ValueError, match=f"bounding boxes of {pairs} pairs of rails overlap"):
        track(star(4500))
    assert len(track(star(4472)).rails) == 4472  # 9,997,156 pairs


def test_render_sizes_past_the_cap(track):
    from gacar.envs.render import TopDownRenderer
    from gacar.envs.track_env import EnvSettings

    for size in (20000, MAX_RENDER_SIZE + 1, 31, 2**70, 512.0):
        with pytest.raises(
            ValueError, match=f"render_size must be a whole number from 32 to {MAX_RENDER_SIZE:,}"
        ):
            EnvSettings(terrain=track, render_size=size)
        with pytest.raises(
            ValueError, match=f"size must be a whole number from 32 to {MAX_RENDER_SIZE:,}"
        ):
            TopDownRenderer(track, size=size)
    EnvSettings(terrain=track, render_size=MAX_RENDER_SIZE)


def test_start_noise_past_the_caps(track):
    from gacar.envs.track_env import EnvSettings

    bad = [(1e300, 1e300), (MAX_POSITION_NOISE * 1.01, 0.0), (0.0, MAX_HEADING_NOISE + 0.01),
           (-1.0, 0.0), (np.nan, 0.0), (1 + 1j, 0.0), ("1", 0.0), (True, 0.0), (1.0,)]  # fmt: skip
    for noise in bad:
        with pytest.raises(ValueError, match=r"start_noise must be .*from 0 to 10000 m.*rad"):
            BatchSim(track, 1, start_noise=noise)
        with pytest.raises(ValueError, match="start_noise must be"):
            EnvSettings(terrain=None, start_noise=noise)  # before a per-episode road
    BatchSim(track, 2, start_noise=(MAX_POSITION_NOISE, MAX_HEADING_NOISE)).reset(seed=1)


def test_complex_actions_are_refused_never_taken_as_their_real_part():
    from gacar.envs.track_env import TrackEnv
    from gacar.envs.vector_env import TrackVectorEnv

    env = TrackEnv(terrain=3, roads=5, candidates=100)
    envs = TrackVectorEnv(2, terrain=3, roads=5, candidates=100)
    env.reset(seed=0)
    envs.reset(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no ComplexWarning either
        for action in (np.array([1 + 2j, 0.5]), [1j, 0.0], np.array(["1", "0"]), [True, False]):
            with pytest.raises(ValueError, match=r"actions must be numbers .*real, not complex"):
                env.step(action)
            with pytest.raises(
                ValueError, match=r"actions must be numbers .*real, not complex"
            ) as info:
                envs.step(np.array([action, action]))
            assert "\n" not in str(info.value)
    env.step(np.array([1, 0]))  # integers are numbers
    envs.step(np.zeros((2, 2), np.float32))


def test_networks_past_the_cap_are_refused_by_file_and_run(small_run, tmp_path):
    layers = [10, 20_000, 2]  # 260,002 weights and biases, of a new run's 10 inputs
    size = gacar.genome_size(layers)
    assert size > MAX_GENOME
    document = {"format": "gacar-network", "version": 1, "layers": layers, "activation": "tanh",
                "weights": [[[0] * 10] * 20_000, [[0] * 20_000] * 2],
                "biases": [[0] * 20_000, [0] * 2]}  # fmt: skip
    (tmp_path / "big.json").write_text(json.dumps(document))
    message = f"make a network of {size:,} weights and biases, more than the {MAX_GENOME:,}"
    with pytest.raises(NetworkFileError, match=message):
        load_network(tmp_path / "big.json")
    line = cli("test", tmp_path / "big.json").one_error_line("test")
    assert message in line and "big.json" in line
    with pytest.raises(ValueError, match=message):
        save_network(tmp_path / "out.json", np.zeros(size, np.float32), tuple(layers))
    assert not (tmp_path / "out.json").exists()
    # A run of such networks: its header is refused, by `gacar test RUN` as by the loader.
    header = scan(small_run / "run.msgpack", inflate=False).header
    header = {**header, "config": {**header["config"], "layers": layers}}
    (tmp_path / "big run").mkdir()
    with RunWriter(tmp_path / "big run" / "run.msgpack", header):
        pass
    with pytest.raises(RunFileError, match=message):
        load_run(tmp_path / "big run")
    line = cli("test", tmp_path / "big run", "--terrains", "1").one_error_line("test")
    assert message in line and "bad header" in line


# --- one line, always --------------------------------------------------------------------


def test_warnings_before_an_error_are_folded_into_its_line_or_dropped(monkeypatch, capsys):
    import gacar.commands.formats as formats

    def noisy(args: object) -> int:
        np.float64(1e308) * 10  # numpy's RuntimeWarning: overflow
        warnings.warn("a gacar warning\nover two lines", GacarWarning, stacklevel=1)
        warnings.warn("a gacar warning\nover two lines", GacarWarning, stacklevel=1)
        raise ValueError("an error\n  over two lines")

    monkeypatch.setattr(formats, "_run", noisy)
    assert main(["formats", "RUN"]) == 2
    err = capsys.readouterr().err
    assert err == (
        "gacar formats: error: an error over two lines "
        "(warned before it: a gacar warning over two lines)\n"
    )

    def warns(args: object) -> int:
        np.float64(1e308) * 10
        warnings.warn("first\nline", GacarWarning, stacklevel=1)
        return 0

    monkeypatch.setattr(formats, "_run", warns)
    assert main(["formats", "RUN"]) == 0
    lines = capsys.readouterr().err.splitlines()
    assert "gacar formats: warning: first line" in lines
    assert all(line.startswith("gacar formats: warning: ") for line in lines)


# --- a run folder that completes itself --------------------------------------------------


def _summary(path: Path) -> dict:
    return json.loads(path.read_text())


def test_plot_and_resume_bring_back_a_missing_summary_and_best_network(small_run, tmp_path):
    run = Path(shutil.copytree(small_run, tmp_path / "run"))
    summary, network = run / "summary.json", run / "best_network.json"
    original_summary, original_network = _summary(summary), _summary(network)
    assert original_network["meta"].pop("run") == str(small_run)
    charts = sorted(p.name for p in run.glob("*.png"))

    def same(folder: Path) -> None:
        found = _summary(summary)
        # Only the wall time differs: the run file keeps the generations' time, not the
        # training command's; and the network's meta names the folder as it was given.
        assert found.pop("wall_seconds") >= 0
        assert found == {k: v for k, v in original_summary.items() if k != "wall_seconds"}
        found = _summary(network)
        assert found["meta"].pop("run") == str(folder)
        assert found == original_network

    summary.unlink()
    network.unlink()
    plotted = cli("plot", run, cwd=tmp_path)
    assert plotted.code == 0 and plotted.err == "", plotted
    assert f"{summary} (re-created from the run file)" in plotted.out
    same(run)
    again = cli("plot", run, cwd=tmp_path)  # a whole folder is left as it is
    assert again.code == 0 and "re-created" not in again.out, again
    same(run)

    summary.unlink()
    network.unlink()
    for chart in run.glob("*.png"):
        chart.unlink()
    resumed = cli("train", "--quiet", "--resume", run.relative_to(tmp_path), cwd=tmp_path)
    assert resumed.code == 0 and resumed.err == "", resumed
    assert "nothing to train" in resumed.out and "re-created from the run file" in resumed.out
    same(Path("run"))
    assert sorted(p.name for p in run.glob("*.png")) == charts
    resumed = cli("train", "--quiet", "--resume", run, cwd=tmp_path)
    assert resumed.code == 0 and "re-created" not in resumed.out, resumed


def test_a_summary_of_fewer_generations_is_brought_up_to_the_run_file(small_run, tmp_path):
    """A kill between closing the run file and writing the summary of a resumed session
    leaves the first session's summary and network: both are written again."""
    short = tmp_path / "short"
    assert main(["train", "--quiet", "--generations", "1", *SMALL, "--out", str(short)]) == 0
    run = Path(shutil.copytree(small_run, tmp_path / "run"))
    original = _summary(run / "summary.json")
    shutil.copy(short / "summary.json", run / "summary.json")
    plotted = cli("plot", run, "--out", tmp_path / "charts")
    assert plotted.code == 0, plotted
    found = _summary(run / "summary.json")
    assert found.pop("wall_seconds") >= 0 and found["generations"] == RECORDED_GENERATIONS
    assert found == {k: v for k, v in original.items() if k != "wall_seconds"}


def test_plot_leaves_a_run_being_written_to_its_writer(small_run, tmp_path):
    run = Path(shutil.copytree(small_run, tmp_path / "run"))
    (run / "summary.json").unlink()
    writer = RunWriter.locking(run / "run.msgpack")  # a trainer holds the file
    try:
        plotted = cli("plot", run)
    finally:
        writer.close()
    assert plotted.code == 0, plotted
    assert not (run / "summary.json").exists()
