"""What a training run leaves in its output folder: ``run.msgpack`` (the run file,
written as the run goes by :class:`~gacar.runs.recorder.RunRecorder`), ``summary.json``
(the run at a glance), ``best_network.json`` (the network the run exports) and the
charts of :mod:`gacar.charts`.

A folder completes itself: a run killed after closing its run file but before writing
its summary and network (or while writing them) leaves a folder that ``gacar plot`` and
``gacar train --resume`` bring back whole (:func:`complete_run`), both files written from
the run file as the trainer would have written them.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from gacar.charts import Progress, draw_charts
from gacar.inputs import read_input
from gacar.network_file import NetworkFileError, load_network, save_network
from gacar.networks import Graphs, graph_digest
from gacar.roads import stored_seed
from gacar.runs.codec import MAX_TEXT
from gacar.runs.load import RUN_FILE as RUN_FILE
from gacar.runs.load import run_file as run_file
from gacar.runs.recorder import RunRecorder as RunRecorder  # the run file of the folder
from gacar.runs.schema import GenerationStats
from gacar.sensors import RaySettings

if TYPE_CHECKING:
    from gacar.trainer import Trainer


def summarize(trainer: Trainer, wall_seconds: float) -> dict[str, Any]:
    """The run at a glance, its training roads and its validation roads apart.

    Training cars live at most the lifetime schedule's seconds, often too short for a
    whole road (a default road takes about 50 s, the default lifetime ends at 30 s), while
    validation drives each validated car to the end of its road: a run that never
    finishes a training road may complete every validation road. So the summary says
    each: ``first_training_finish_generation`` (the first generation with a car at the
    mode's finish line on a training terrain; ``first_completed_generation`` is its older
    name, kept for readers of earlier summaries) and ``min_finish_time`` (the shortest of
    those finishes) for training; ``first_validation_finish_generation`` and
    ``first_full_validation_generation`` (the first generation whose validated car
    reached the end of one validation road, of every one) and ``best_validation`` (the
    exported network's score, with ``confirmed`` the share of the
    ``confirmation_terrains`` it completed) for validation. Each is None where nothing
    happened.
    """
    history = trainer.history
    finishes = [s.min_finish_time for s in history if math.isfinite(s.min_finish_time)]
    first = next((s.generation for s in history if s.finished > 0), None)
    scored = [(s.generation, s.validation) for s in history if s.validation is not None]
    return {
        "mode": trainer.config.mode,
        "seed": stored_seed(trainer.config.seed),
        "terrain_seed": stored_seed(trainer.config.terrain.seed),
        "generations": len(history),
        "first_completed_generation": first,
        "first_training_finish_generation": first,
        "final_lifetime": history[-1].lifetime if history else None,
        "min_finish_time": min(finishes) if finishes else None,
        "best_fitness": trainer.best_fitness if history else None,
        "best_generation": trainer.best_generation if history else None,
        "best_validation": _best_validation(trainer),
        "first_validation_finish_generation": next((g for g, v in scored if v.completed > 0), None),
        "first_full_validation_generation": next((g for g, v in scored if v.completed == 1), None),
        "terrains": trainer.config.terrains,
        "validation_terrains": trainer.config.validation_terrains,
        "confirmation_terrains": trainer.config.confirmation_terrains,
        "agent_steps": sum(s.agent_steps for s in history),
        "wall_seconds": round(wall_seconds, 3),
    }


#: Keys summaries gained after their first version: a summary without them, written by
#: an earlier gacar, is still its run's (:func:`complete_run` leaves it as it is).
LATER_KEYS = frozenset(
    {
        "first_training_finish_generation",
        "first_validation_finish_generation",
        "first_full_validation_generation",
        "validation_terrains",
        "confirmation_terrains",
    }
)


def _best_validation(trainer: Trainer) -> dict[str, Any] | None:
    """The validation score of the exported network, when the run validates."""
    if not trainer.history or trainer.history[0].validation is None:
        return None
    validation = trainer.history[trainer.best_generation].validation
    return None if validation is None else validation.to_dict()


def describe_run(summary: dict[str, Any]) -> list[str]:
    """What a run achieved, in words, from its :func:`summarize` summary: a line for the
    training roads and, when the run validates, one for the validation roads, so that a
    run whose cars never outlive a training road but complete every validation road
    reads as one that learned to drive."""
    first, lifetime = summary["first_training_finish_generation"], summary["final_lifetime"]
    if first is None:
        training = (
            "training roads: no car finished a training road within its lifetime "
            f"({lifetime:g} s in the last generation)"
        )
    else:
        training = (
            f"training roads: first finish in generation {first}, "
            f"fastest {summary['min_finish_time']:.1f} s"
        )
    lines = [f"{training}; best fitness {summary['best_fitness']:.1f}"]
    validation = summary["best_validation"]
    if validation is not None:
        lines.append(_validation_words(summary, validation))
    return lines


def _validation_words(summary: dict[str, Any], validation: dict[str, Any]) -> str:
    """The validation line of :func:`describe_run`."""
    count = summary["validation_terrains"]
    one = summary["first_validation_finish_generation"]
    every = summary["first_full_validation_generation"]
    if one is None:
        reached = "none completed yet"
    elif every is None:
        reached = f"first one completed in generation {one}, not yet all {count}"
    elif every == one:
        reached = f"all {count} first completed in generation {one}"
    else:
        reached = f"first one completed in generation {one}, all {count} in generation {every}"
    exported = f"{validation['completed']:.0%} completed"
    if validation["finish_time"] is not None:
        exported += f" in {validation['finish_time']:.1f} s on average"
    else:
        exported += f", {validation['progress']:.0%} of the checkpoints passed on average"
    if "driving_score" in validation:
        exported += f", driving score {validation['driving_score']:.4f}"
    if "confirmed" in validation:
        confirming = summary.get("confirmation_terrains")
        exported += f", {validation['confirmed']:.0%} of {confirming} confirmation roads"
    return (
        f"validation roads ({count}, driven to the end): {reached}; exported network "
        f"(generation {summary['best_generation']}): {exported}"
    )


#: The summary and the exported network of a run folder.
SUMMARY = "summary.json"
BEST_NETWORK = "best_network.json"
#: What a summary holds that its run file does not give back: the time the training
#: command took. A summary :func:`complete_run` writes gives the generations' own time
#: (their stats' ``seconds``, summed) instead.
WALL_SECONDS = "wall_seconds"


def write_run(trainer: Trainer, folder: Path, wall_seconds: float) -> dict[str, Any]:
    """Writes every file of a finished (or interrupted) run; returns the summary."""
    folder.mkdir(parents=True, exist_ok=True)
    summary = summarize(trainer, wall_seconds)
    _write_json(folder / SUMMARY, summary)
    if trainer.best_genome is not None:
        _save_best(trainer, folder, summary["best_validation"])
    if trainer.history:
        draw_run_charts(trainer.history, folder, trainer.config.mode, trainer.network_sizes)
    return summary


def _save_best(trainer: Trainer, folder: Path, validation: dict[str, Any] | None) -> None:
    assert trainer.best_genome is not None
    save_network(
        folder / BEST_NETWORK,
        trainer.best_genome,
        trainer.config.layers,
        {
            "run": str(folder),
            "generation": trainer.best_generation,
            "fitness": trainer.best_fitness if validation is None else validation["fitness"],
            "mode": trainer.config.mode,
            "validation": validation,
        },
        trainer.config.rays,
    )


def complete_run(trainer: Trainer, folder: Path, charts: bool = False) -> list[Path]:
    """Re-creates the summary and the best network of the run folder ``folder`` that
    lacks them, or holds those of other generations (a run killed between closing its run
    file and writing them, in a resumed session too), from ``trainer``: the trainer of
    its run file, resumed without training (:meth:`gacar.trainer.Trainer.resume`). Each
    is what :func:`write_run` wrote, but for the summary's :data:`WALL_SECONDS` (and the
    network's ``meta.run`` where the folder is named otherwise than it was). With
    ``charts``, the charts are drawn again when anything was re-created. Returns the
    files written; a folder that is whole is left as it is. Callers check the paths
    first (:mod:`gacar.outputs`)."""
    if not trainer.history:
        return []
    written = []
    summary = summarize(trainer, sum(s.seconds for s in trainer.history))
    if not _same_summary(folder / SUMMARY, summary):
        _write_json(folder / SUMMARY, summary)
        written.append(folder / SUMMARY)
    best = trainer.best_genome
    config = trainer.config
    if best is not None and not _same_network(
        folder / BEST_NETWORK, best, config.layers, config.rays
    ):
        _save_best(trainer, folder, summary["best_validation"])
        written.append(folder / BEST_NETWORK)
    if charts and written:
        written += draw_run_charts(
            trainer.history, folder, trainer.config.mode, trainer.network_sizes
        )
    return written


def is_complete(folder: Path, generations: int) -> bool:
    """Whether a run folder whose run file holds ``generations`` (at least one) holds a
    best network and the summary of as many generations: a quick look, before a trainer
    is made to see what :func:`complete_run` would write."""
    summary = _read_summary(folder / SUMMARY)
    return (
        summary is not None
        and summary.get("generations") == generations
        and (folder / BEST_NETWORK).exists()
    )


def _read_summary(path: Path) -> dict[str, Any] | None:
    """The summary ``path`` holds, or ``None`` (no such file, not a summary)."""
    if not path.exists():
        return None
    try:
        found = json.loads(read_input(path, "summary", ValueError, MAX_TEXT))
    except (ValueError, RecursionError):  # JSONDecodeError and UnicodeDecodeError too
        return None
    return found if isinstance(found, dict) else None


def _same_summary(path: Path, summary: dict[str, Any]) -> bool:
    """Whether ``path`` holds ``summary`` (its wall time aside, and the
    :data:`LATER_KEYS` that a summary of an earlier gacar lacks)."""
    found = _read_summary(path)
    if found is None:
        return False
    found.pop(WALL_SECONDS, None)
    older = LATER_KEYS - found.keys()  # a summary of an earlier gacar lacks them
    return found == {k: v for k, v in summary.items() if k != WALL_SECONDS and k not in older}


def _same_network(path: Path, genome: Any, layers: Sequence[int], rays: RaySettings) -> bool:
    """Whether ``path`` is a network file of ``genome`` sensing ``rays`` (its meta aside:
    it may be edited)."""
    if not path.exists():
        return False
    try:
        found = load_network(path)
    except NetworkFileError:
        return False
    if found.rays != rays:
        return False
    if isinstance(genome, Graphs) or isinstance(found.genome, Graphs):
        both = isinstance(genome, Graphs) and isinstance(found.genome, Graphs)
        return both and graph_digest(genome) == graph_digest(found.genome)
    same_values = np.asarray(genome, np.float32).tobytes() == found.genome.tobytes()
    return found.layers == tuple(layers) and same_values


def draw_run_charts(
    history: Sequence[GenerationStats],
    folder: Path,
    mode: str,
    network_sizes: Sequence[tuple[float, float, float, float]],
) -> list[Path]:
    """Draws the charts of a run's history (and its networks' sizes,
    :func:`gacar.networks.size_row` per generation) into ``folder``; returns the files
    written."""
    column = {
        name: np.array([getattr(s, name) for s in history], dtype=float)
        for name in ("generation", "max_fitness", "mean_fitness", "lifetime", "min_finish_time")
    }
    scores = [s.validation for s in history]  # None, without validation, gives NaN
    validation = {
        f"validation_{name}": np.array([getattr(v, name, math.nan) for v in scores], dtype=float)
        for name in ("completed", "finish_time")
    }
    sizes = np.array(network_sizes, dtype=float).reshape(len(history), 4)
    names = ("best_nodes", "best_links", "mean_nodes", "mean_links")
    size = {name: sizes[:, k] for k, name in enumerate(names)}
    return draw_charts(Progress(**column, **validation, **size), folder, f"gacar {mode}")


def _write_json(path: Path, data: Any) -> None:
    path.write_text(json.dumps(data, indent=1, allow_nan=False) + "\n", encoding="utf-8")
