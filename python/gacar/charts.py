"""The paper's training charts (``fitness.png``, Fig. 9; ``lifetime.png``, Fig. 10b;
``finish_time.png``, Fig. 13, or the validation roads' finishing times when no car
finished a training road), ``validation.png`` and, for NEAT runs, ``network_size.png``,
drawn from a run's :class:`Progress`; the README says what each shows."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gacar.figures import legend, png

SIZE = {"figsize": (8, 4.5), "dpi": 120}


@dataclass(frozen=True)
class Progress:
    """What the charts draw: one value per generation in each array, NaN where a
    generation has none (no finisher, no validation, no validated finish)."""

    generation: np.ndarray
    max_fitness: np.ndarray
    mean_fitness: np.ndarray
    lifetime: np.ndarray
    min_finish_time: np.ndarray
    validation_completed: np.ndarray
    validation_finish_time: np.ndarray
    #: Nodes and links of each generation's exported car's graph network and their
    #: population means (:func:`gacar.networks.size_row`; NaN for fixed networks).
    best_nodes: np.ndarray
    best_links: np.ndarray
    mean_nodes: np.ndarray
    mean_links: np.ndarray


def fitness_chart(run: Progress, path: Path, title: str) -> None:
    """Max and mean fitness per generation, with the mean's trend line."""
    generations, mean = run.generation, run.mean_fitness
    with png(path, **SIZE) as figure:
        ax = figure.add_subplot()
        ax.plot(generations, run.max_fitness, color="tab:blue", label="max fitness")
        ax.plot(generations, mean, color="tab:green", label="average fitness")
        if len(generations) >= 2:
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


def lifetime_chart(run: Progress, path: Path, title: str) -> None:
    """Max lifetime and max fitness against the generation, on twin y axes."""
    with png(path, **SIZE) as figure:
        ax = figure.add_subplot()
        ax.plot(run.generation, run.max_fitness, color="tab:blue", label="max fitness")
        ax.set(xlabel="generation", ylabel="fitness", title=title)
        twin = ax.twinx()
        twin.step(
            run.generation, run.lifetime, where="post", color="tab:orange", label="max lifetime"
        )
        twin.set_ylabel("lifetime (s)")
        legend(ax, twin, loc="upper left")
        ax.grid(alpha=0.3)


def finish_time_chart(run: Progress, path: Path, label: str) -> bool:
    """Finishing times per generation: the minimum on the training roads (Fig. 13) or,
    in a run whose cars never finish a training road within their lifetime, the mean on
    the validation roads of each generation's validated car, who drives them to the end
    (titled and labelled so; the mean over the roads it completed). Returns False (and
    draws nothing) when no car finished either."""
    training = np.isfinite(run.min_finish_time)
    if training.any():
        shown, times = training, run.min_finish_time
        ylabel, title = "minimum finishing time (s)", "minimum finishing time, training roads"
    else:
        shown, times = np.isfinite(run.validation_finish_time), run.validation_finish_time
        ylabel = "mean finishing time on validation roads (s)"
        title = "finishing time, validation roads (no car finished a training road)"
    if not shown.any():
        return False
    with png(path, **SIZE) as figure:
        ax = figure.add_subplot()
        ax.plot(run.generation[shown], times[shown], marker=".", color="tab:purple")
        ax.set(xlabel="generation", ylabel=ylabel, title=f"{label}: {title}")
        ax.grid(alpha=0.3)
    return True


def validation_chart(run: Progress, path: Path, title: str) -> bool:
    """Training fitness (left) beside validation completion and finishing time (right);
    returns False (and draws nothing) when the run has no validation."""
    validated = np.isfinite(run.validation_completed)
    if not validated.any():
        return False
    with png(path, **SIZE) as figure:
        left, right = figure.subplots(1, 2)
        left.plot(run.generation, run.max_fitness, color="tab:blue", label="max")
        left.plot(run.generation, run.mean_fitness, color="tab:green", label="mean")
        left.set(xlabel="generation", ylabel="training fitness", title="training terrains")
        left.legend(loc="lower right")
        left.grid(alpha=0.3)
        x = run.generation[validated]
        completed = 100 * run.validation_completed[validated]
        right.plot(x, completed, color="tab:red", label="completed")
        right.set(
            xlabel="generation", ylabel="completed (%)", ylim=(-2, 102), title="validation terrains"
        )
        twin = right.twinx()
        twin.plot(
            x,
            run.validation_finish_time[validated],
            color="tab:purple",
            marker=".",
            linestyle="none",
            label="mean finish time",
        )
        twin.set_ylabel("mean finish time (s)")
        legend(right, twin, loc="lower right")
        right.grid(alpha=0.3)
        figure.suptitle(title)
    return True


def network_size_chart(run: Progress, path: Path, title: str) -> bool:
    """Nodes and links of the graph networks over the run (the generation's exported
    car, and the population mean dashed); returns False (and draws nothing) for a run of
    fixed networks."""
    grown = np.isfinite(run.best_nodes)
    if not grown.any():
        return False
    x = run.generation[grown]
    with png(path, **SIZE) as figure:
        ax = figure.add_subplot()
        ax.plot(x, run.best_nodes[grown], color="tab:blue", label="nodes, best car")
        ax.plot(x, run.mean_nodes[grown], color="tab:blue", ls="--", label="nodes, mean")
        ax.set(xlabel="generation", ylabel="nodes (hidden and outputs)", title=title)
        twin = ax.twinx()
        twin.plot(x, run.best_links[grown], color="tab:red", label="links, best car")
        twin.plot(x, run.mean_links[grown], color="tab:red", ls="--", label="links, mean")
        twin.set_ylabel("enabled links the network evaluates")
        legend(ax, twin, loc="upper left")
        ax.grid(alpha=0.3)
    return True


def draw_charts(run: Progress, folder: Path, label: str) -> list[Path]:
    """Draws every chart that has data into ``folder``; returns the files written."""
    folder = Path(folder)
    written = [folder / "fitness.png", folder / "lifetime.png"]
    fitness_chart(run, written[0], f"{label}: fitness")
    lifetime_chart(run, written[1], f"{label}: max lifetime and max fitness")
    finish = folder / "finish_time.png"
    if finish_time_chart(run, finish, label):
        written.append(finish)
    validation = folder / "validation.png"
    if validation_chart(run, validation, f"{label}: training fitness and validation"):
        written.append(validation)
    sizes = folder / "network_size.png"
    if network_size_chart(run, sizes, f"{label}: network size"):
        written.append(sizes)
    return written
