"""The paper's training charts, drawn with matplotlib (Agg, no display needed).

* ``fitness.png`` (Fig. 9): max and mean fitness per generation, with a straight trend
  line fitted to the mean by least squares;
* ``lifetime.png`` (Fig. 10b): max lifetime and max fitness on twin y axes;
* ``finish_time.png`` (Fig. 13): the minimum finishing time of each generation that had a
  finisher (drawn when any generation had one);
* ``validation.png`` (runs with validation terrains): beside the training max and mean
  fitness, the share of validation terrains the generation's best validated car
  completed and its mean finishing time there.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from gacar.trainer import GenerationStats


def _figure():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(8, 4.5), dpi=120)
    FigureCanvasAgg(figure)
    return figure


def fitness_chart(history: Sequence[GenerationStats], path: Path, title: str) -> None:
    """Max and mean fitness per generation, with the mean's trend line."""
    generations = np.array([s.generation for s in history])
    mean = np.array([s.mean_fitness for s in history])
    figure = _figure()
    ax = figure.add_subplot()
    ax.plot(generations, [s.max_fitness for s in history], color="tab:blue", label="max fitness")
    ax.plot(generations, mean, color="tab:green", label="average fitness")
    if len(history) >= 2:
        slope, intercept = np.polyfit(generations, mean, 1)
        ax.plot(
            generations,
            slope * generations + intercept,
            color="tab:red",
            label=f"trend of the average ({slope:+.2f} / generation)",
        )
    ax.set(xlabel="generation", ylabel="fitness", title=title)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left")
    figure.tight_layout()
    figure.savefig(path)


def lifetime_chart(history: Sequence[GenerationStats], path: Path, title: str) -> None:
    """Max lifetime and max fitness against the generation, on twin y axes."""
    generations = [s.generation for s in history]
    figure = _figure()
    ax = figure.add_subplot()
    ax.plot(generations, [s.max_fitness for s in history], color="tab:blue", label="max fitness")
    ax.set(xlabel="generation", ylabel="fitness", title=title)
    twin = ax.twinx()
    twin.step(
        generations,
        [s.lifetime for s in history],
        where="post",
        color="tab:orange",
        label="max lifetime",
    )
    twin.set_ylabel("lifetime (s)")
    lines = ax.get_lines() + twin.get_lines()
    ax.legend(lines, [line.get_label() for line in lines], loc="upper left")
    ax.grid(alpha=0.3)
    figure.tight_layout()
    figure.savefig(path)


def finish_time_chart(history: Sequence[GenerationStats], path: Path, title: str) -> bool:
    """Minimum finishing time per generation; returns False (and draws nothing) when no
    car ever finished."""
    points = [(s.generation, s.min_finish_time) for s in history if np.isfinite(s.min_finish_time)]
    if not points:
        return False
    figure = _figure()
    ax = figure.add_subplot()
    x, y = zip(*points, strict=True)
    ax.plot(x, y, marker=".", color="tab:purple")
    ax.set(xlabel="generation", ylabel="minimum finishing time (s)", title=title)
    ax.grid(alpha=0.3)
    figure.tight_layout()
    figure.savefig(path)
    return True


def validation_chart(history: Sequence[GenerationStats], path: Path, title: str) -> bool:
    """Training fitness (left) beside validation completion and finishing time (right);
    returns False (and draws nothing) when the run has no validation."""
    validated = [s for s in history if s.validation is not None]
    if not validated:
        return False
    figure = _figure()
    left, right = figure.subplots(1, 2)
    generations = [s.generation for s in history]
    left.plot(generations, [s.max_fitness for s in history], color="tab:blue", label="max")
    left.plot(generations, [s.mean_fitness for s in history], color="tab:green", label="mean")
    left.set(xlabel="generation", ylabel="training fitness", title="training terrains")
    left.legend(loc="lower right")
    left.grid(alpha=0.3)
    x = [s.generation for s in validated]
    right.plot(
        x, [100 * s.validation.completed for s in validated], color="tab:red", label="completed"
    )
    right.set(
        xlabel="generation", ylabel="completed (%)", ylim=(-2, 102), title="validation terrains"
    )
    twin = right.twinx()
    twin.plot(
        x,
        [s.validation.finish_time for s in validated],
        color="tab:purple",
        marker=".",
        linestyle="none",
        label="mean finish time",
    )
    twin.set_ylabel("mean finish time (s)")
    lines = right.get_lines() + twin.get_lines()
    right.legend(lines, [line.get_label() for line in lines], loc="lower right")
    right.grid(alpha=0.3)
    figure.suptitle(title)
    figure.tight_layout()
    figure.savefig(path)
    return True


def draw_charts(history: Sequence[GenerationStats], folder: Path, label: str) -> list[Path]:
    """Draws every chart that has data into ``folder``; returns the files written."""
    folder = Path(folder)
    written = [folder / "fitness.png", folder / "lifetime.png"]
    fitness_chart(history, written[0], f"{label}: fitness")
    lifetime_chart(history, written[1], f"{label}: max lifetime and max fitness")
    finish = folder / "finish_time.png"
    if finish_time_chart(history, finish, f"{label}: minimum finishing time"):
        written.append(finish)
    validation = folder / "validation.png"
    if validation_chart(history, validation, f"{label}: training fitness and validation"):
        written.append(validation)
    return written
