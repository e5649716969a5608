"""Where generations are driven: the evaluator seam between the GA and the machines.

The trainer, its validation and the test system drive networks through one small
interface, :class:`Evaluator`: ``evaluate(simulators, genomes, max_time, record)``
gives one :class:`~gacar.simulator.Evaluation` per simulator, in order, exactly what
:func:`~gacar.simulator.evaluate_panel` gives. Two implementations:

* :class:`LocalEvaluator` (the default): one call into the core, the shards of all
  tracks on this machine's cores (rayon).
* :class:`RayEvaluator` (``pip install "gacar[ray]"``): the cars and tracks are cut into
  tiles (a chunk of cars on a group of tracks), each tile one Ray task that calls the
  core; the tiles are merged back in order. The simulators go to the object store once
  (``ray.put``) and each worker keeps the ones it has unpacked. A car's result depends
  on nothing but its genome and its track, so the merged result is the one call's, bit
  for bit; tasks are pure, so a task Ray retries after a dead worker gives the same bits.

:func:`make_evaluator` builds one from a backend name (``gacar train --backend``). The
backend is not part of a run's config: like the thread count, it changes the speed,
never a result.
"""

from __future__ import annotations

import itertools
import socket
from collections.abc import Callable, Sequence
from dataclasses import fields
from typing import Any, Protocol

import numpy as np

from gacar.errors import EvaluatorError, GacarError, install_hint
from gacar.simulator import (
    MAX_THREADS,
    Evaluation,
    Graphs,
    Record,
    Simulator,
    check_count,
    check_threads,
    evaluate_panel,
)

#: Backend names, as ``--backend`` takes them.
BACKENDS = ("local", "ray")

#: What to print when Ray is asked for but not installed.
RAY_MISSING = f"--backend ray needs Ray, which is not installed: {install_hint('ray')}"


class Evaluator(Protocol):
    """Drives a batch of genomes on one or more tracks."""

    def evaluate(
        self,
        simulators: Sequence[Simulator],
        genomes: np.ndarray | Graphs,
        max_time: float,
        record: Record | None = None,
    ) -> list[Evaluation]:
        """Every genome on every simulator's track: one :class:`Evaluation` per
        simulator, in order, bit for bit :func:`evaluate_panel`'s."""
        ...

    def close(self) -> None:
        """Releases what the evaluator holds (a Ray connection it opened)."""
        ...


class LocalEvaluator:
    """This machine's cores: :func:`evaluate_panel` with ``threads`` (default: all)."""

    def __init__(self, threads: int | None = None) -> None:
        self.threads = check_threads(threads)  # None, or 1 to MAX_THREADS

    def evaluate(
        self,
        simulators: Sequence[Simulator],
        genomes: np.ndarray | Graphs,
        max_time: float,
        record: Record | None = None,
    ) -> list[Evaluation]:
        return evaluate_panel(simulators, genomes, max_time, self.threads, record)

    def close(self) -> None:
        pass


def concatenate(evaluations: Sequence[Evaluation]) -> Evaluation:
    """The evaluations of consecutive chunks of one population, as one evaluation of the
    whole (cars in chunk order): per-car arrays are joined, recordings padded to the
    longest chunk's length as the core pads them (outputs with 0, poses and rays with
    NaN), ``agent_steps`` added up."""
    if not evaluations:
        raise ValueError("no evaluations to concatenate")
    if len(evaluations) == 1:
        return evaluations[0]
    merged: dict[str, Any] = {}
    for f in fields(Evaluation):
        values = [getattr(e, f.name) for e in evaluations]
        if f.name == "agent_steps":
            merged[f.name] = int(sum(values))
        elif values[0] is None:
            merged[f.name] = None
        elif values[0].ndim >= 2:
            fill = 0 if f.name == "outputs" else np.nan
            longest = max(v.shape[1] for v in values)
            merged[f.name] = np.concatenate([_pad(v, longest, fill) for v in values])
        else:
            merged[f.name] = np.concatenate(values)
    return Evaluation(**merged)


def _pad(values: np.ndarray, length: int, fill: float) -> np.ndarray:
    if values.shape[1] == length:
        return values
    shape = (values.shape[0], length, *values.shape[2:])
    out = np.full(shape, fill, dtype=values.dtype)
    out[:, : values.shape[1]] = values
    return out


def tiles(cars: int, tracks: int, target: int, min_work: int) -> tuple[list, list]:
    """How to cut ``cars x tracks`` drives into about ``target`` tiles of at least
    ``min_work`` drives each (fewer tiles when there is less work): the car ranges and
    the track ranges, each a list of ``(start, stop)``. Tracks are split first (a test
    battery: one car, thousands of terrains), then cars."""
    wanted = max(1, min(target, (cars * tracks) // max(1, min_work)))
    groups = min(tracks, wanted)
    chunks = min(cars, max(1, wanted // groups))
    return _ranges(cars, chunks), _ranges(tracks, groups)


def _ranges(n: int, parts: int) -> list[tuple[int, int]]:
    bounds = np.linspace(0, n, parts + 1).round().astype(int)
    return [(int(a), int(b)) for a, b in itertools.pairwise(bounds) if b > a]


#: A tile's work: ``(simulators, genomes, max_time, threads, record) -> evaluations``.
Work = Callable[..., list[Evaluation]]


def drive_tile(
    simulators: Sequence[Simulator],
    genomes: np.ndarray | Graphs,
    max_time: float,
    threads: int | None,
    record: Record | None,
) -> list[Evaluation]:
    """One tile: one core call, as on a local machine."""
    return evaluate_panel(simulators, genomes, max_time, threads, record)


#: Simulators a Ray worker has unpacked, by object id (the last few panels).
_WORKER_PANELS: dict[str, list[Simulator]] = {}


def _run_tile(
    work: Work,
    panel: list,  # [ObjectRef]: nested, so Ray hands the ref itself, not its value
    track_range: tuple[int, int],
    genomes: Any,
    max_time: float,
    threads: int,
    record: Record | None,
) -> list[Evaluation]:
    import ray

    key = panel[0].hex()
    simulators = _WORKER_PANELS.get(key)
    if simulators is None:
        simulators = ray.get(panel[0])
        while len(_WORKER_PANELS) >= 4:
            _WORKER_PANELS.pop(next(iter(_WORKER_PANELS)))
        _WORKER_PANELS[key] = simulators
    a, b = track_range
    return work(simulators[a:b], genomes, max_time, threads, record)


class RayEvaluator:
    """Drives tiles of a batch as Ray tasks, on the cluster at ``address`` (default:
    start a local Ray; an already initialised Ray is used as it is).

    ``cpus_per_task`` cores per task (the core's thread count inside it); about
    ``tasks_per_cpu`` tiles per cluster core, each at least ``min_work`` drives (car x
    track), so that a task is worth its overhead. ``work`` replaces the tile's work (for
    tests: a tile that kills its worker the first time). A cluster that cannot be
    reached, or fails a task for good, is a :class:`GacarError`.
    """

    def __init__(
        self,
        address: str | None = None,
        cpus_per_task: int = 1,
        tasks_per_cpu: int = 2,
        min_work: int = 32,
        max_retries: int = 3,
        work: Work = drive_tile,
    ) -> None:
        cpus_per_task = check_count("cpus_per_task", cpus_per_task, 1, MAX_THREADS)
        ray = import_ray()
        self.address = address
        self.cpus_per_task = cpus_per_task
        self.tasks_per_cpu = tasks_per_cpu
        self.min_work = min_work
        self._owns = False
        if not ray.is_initialized():
            _check_reachable(address)
            try:
                ray.init(address=address, include_dashboard=False, log_to_driver=False)
            except Exception as exc:  # Ray raises several kinds; all mean "not reachable"
                where = address or "a local Ray"
                raise GacarError(
                    f"cannot start or reach the Ray cluster at {where}: {_first_line(exc)}"
                ) from None
            self._owns = True
        self._ray = ray
        self._work = ray.put(work)
        self._remote = ray.remote(_run_tile).options(
            num_cpus=cpus_per_task, max_retries=max_retries, retry_exceptions=False
        )
        self._panel_key: tuple[int, ...] | None = None
        self._panel_simulators: tuple[Simulator, ...] = ()
        self._panel_ref: Any = None

    def _panel(self, simulators: Sequence[Simulator]) -> Any:
        """The object-store copy of these simulators, put once while they stay the same."""
        key = tuple(id(s) for s in simulators)
        if key != self._panel_key:
            self._panel_ref = self._ray.put(list(simulators))
            self._panel_key = key
            self._panel_simulators = tuple(simulators)  # keeps the ids valid
        return self._panel_ref

    def _cpus(self) -> int:
        return max(1, int(self._ray.cluster_resources().get("CPU", 1)))

    def evaluate(
        self,
        simulators: Sequence[Simulator],
        genomes: np.ndarray | Graphs,
        max_time: float,
        record: Record | None = None,
    ) -> list[Evaluation]:
        panel = self._panel(simulators)
        cars = len(genomes)
        target = self._cpus() * self.tasks_per_cpu // self.cpus_per_task
        car_ranges, track_ranges = tiles(cars, len(simulators), target, self.min_work)
        futures = [
            [
                self._remote.remote(
                    self._work,
                    [panel],
                    track_range,
                    _chunk(genomes, a, b),
                    max_time,
                    self.cpus_per_task,
                    record,
                )
                for a, b in car_ranges
            ]
            for track_range in track_ranges
        ]
        try:
            self._wait([f for row in futures for f in row])
            results = [self._ray.get(row) for row in futures]
        except self._ray.exceptions.RayError as exc:
            raise EvaluatorError(f"the Ray cluster failed a batch: {_first_line(exc)}") from None
        merged: list[Evaluation] = []
        for row in results:  # one row per track group, one column per car chunk
            merged += [concatenate([chunk[t] for chunk in row]) for t in range(len(row[0]))]
        return merged

    def _wait(self, pending: list, poll: float = 10.0) -> None:
        """Waits for every task; a cluster left without a live node with CPUs (tasks
        that could never run) is an :class:`EvaluatorError`, not a wait for ever."""
        while pending:
            _, pending = self._ray.wait(pending, num_returns=len(pending), timeout=poll)
            if pending and not any(
                node.get("Alive") and node.get("Resources", {}).get("CPU", 0) > 0
                for node in self._ray.nodes()
            ):
                raise EvaluatorError("the Ray cluster failed a batch: no live worker node left")

    def close(self) -> None:
        if self._owns and self._ray.is_initialized():
            self._ray.shutdown()
        self._owns = False


def _check_reachable(address: str | None, timeout: float = 5.0) -> None:
    """A :class:`GacarError` when ``host:port`` (or ``ray://host:port``) takes no TCP
    connection within ``timeout`` seconds: Ray itself would wait for a long time."""
    if address is None or address == "auto" or ":" not in address:
        return
    host, _, port = address.removeprefix("ray://").rpartition(":")
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except (OSError, ValueError) as exc:
        raise GacarError(
            f"cannot start or reach the Ray cluster at {address}: {_first_line(exc)}"
        ) from None


def _chunk(genomes: np.ndarray | Graphs, a: int, b: int) -> np.ndarray | Graphs:
    if isinstance(genomes, Graphs):
        return genomes.select(list(range(a, b)))  # pickled as its node lists, exact
    return np.ascontiguousarray(genomes[a:b])


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]


def import_ray() -> Any:
    """The ``ray`` module, or a :class:`GacarError` naming the extra to install."""
    try:
        import ray
    except ImportError:
        raise GacarError(RAY_MISSING) from None
    return ray


def make_evaluator(
    backend: str = "local", address: str | None = None, threads: int | None = None
) -> Evaluator:
    """The evaluator of ``--backend`` (``local`` with ``threads``, or ``ray`` on the
    cluster at ``address``, default a local Ray)."""
    if backend == "local":
        if address is not None:
            raise GacarError("--ray-address needs --backend ray")
        return LocalEvaluator(threads)
    if backend == "ray":
        return RayEvaluator(address, cpus_per_task=check_threads(threads) or 1)
    raise GacarError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
