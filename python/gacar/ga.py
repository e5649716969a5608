"""The genetic operators that turn one generation of genomes into the next.

A genome is the flat float32 vector of one car's network weights and biases; a population
is a ``(P, G)`` array of them. One generation step follows the paper:

1. **Population upkeep**: the ``elites`` fittest genomes pass unchanged (never mutated), so
   the best fitness of a deterministic simulation never falls.
2. **Gene pool**: every agent enters the pool as many times as its fitness; each child
   draws two parents from it.
3. **Uniform crossover**: each weight and bias comes from the first parent with probability
   ``crossover_rate``, else from the second.
4. **Mutation**: each weight and bias of each child, with probability ``mutation_rate``,
   gets a uniform ``U(-mutation_scale, mutation_scale)`` added.

Every random choice comes from one ``numpy.random.Generator`` that the caller passes in
for the whole run, so the same seed gives the same run, bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gacar.checks import is_real, is_whole

__all__ = [
    "GAConfig",
    "GenerationInfo",
    "crossover",
    "draw_parents",
    "elite_indices",
    "gene_pool_probabilities",
    "mutate",
    "next_generation",
    "random_population",
]

GENOME_DTYPE = np.float32
#: The paper's elites, GAConfig's default.
_DEFAULT_ELITES = 2


@dataclass(frozen=True)
class GAConfig:
    """The genetic algorithm's settings; the defaults are the paper's.

    Attributes:
        population: number of agents (genomes) per generation, at least 1.
        elites: how many of the fittest genomes pass unchanged, in ``[0, population]``.
        crossover_rate: chance that a gene comes from the first parent, in ``[0, 1]``.
        mutation_rate: chance that a child's gene is mutated, in ``[0, 1]``.
        mutation_scale: a mutation adds ``U(-mutation_scale, mutation_scale)``, in
            ``[0, MAX_SCALE]``.
        init_scale: generation 0 draws genes from ``U(-init_scale, init_scale)``, in
            ``[0, MAX_SCALE]``.
    """

    population: int = 75
    elites: int = _DEFAULT_ELITES
    crossover_rate: float = 0.5
    mutation_rate: float = 0.05
    mutation_scale: float = 1.0
    init_scale: float = 1.0

    def __post_init__(self) -> None:
        _check_count("population", self.population, low=1)
        _check_count("elites", self.elites, low=0)
        if self.elites > self.population:
            if self.elites == _DEFAULT_ELITES:
                # Most likely only the population was given: say what it must be.
                raise ValueError(
                    f"population must be at least {self.elites}, the number of elites (the "
                    f"fittest genomes kept unchanged each generation), got {self.population}"
                )
            _check_count("elites", self.elites, low=0, high=self.population)
        _check_rate("crossover_rate", self.crossover_rate)
        _check_rate("mutation_rate", self.mutation_rate)
        _check_scale("mutation_scale", self.mutation_scale)
        _check_scale("init_scale", self.init_scale)

    def random_population(self, rng: np.random.Generator, genome_size: int) -> np.ndarray:
        """Generation 0 for genomes of ``genome_size`` genes, see :func:`random_population`."""
        return random_population(rng, self.population, genome_size, self.init_scale)

    def next_generation(
        self, genomes: np.ndarray, fitness: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, GenerationInfo]:
        """The next generation under these settings, see :func:`next_generation`."""
        _check_genomes(genomes)
        if genomes.shape[0] != self.population:
            raise ValueError(
                f"genomes must hold population={self.population} rows, got shape {genomes.shape}"
            )
        return next_generation(
            genomes,
            fitness,
            rng,
            elites=self.elites,
            crossover_rate=self.crossover_rate,
            mutation_rate=self.mutation_rate,
            mutation_scale=self.mutation_scale,
        )


@dataclass(frozen=True)
class GenerationInfo:
    """Where each genome of a new generation came from (read-only arrays).

    Row ``i < E`` of the new population is the old genome ``elites[i]``; row ``E + k`` is
    child ``k``, bred from old genomes ``parents[k, 0]`` and ``parents[k, 1]``.

    Attributes:
        elites: ``(E,)`` int64, old indices of the elites, fittest first.
        parents: ``(P - E, 2)`` int64, old indices of each child's two parents.
        from_first_parent: ``(P - E, G)`` bool, genes the child took from its first parent.
        mutated: ``(P - E, G)`` bool, genes of the child that were mutated.
    """

    elites: np.ndarray
    parents: np.ndarray
    from_first_parent: np.ndarray
    mutated: np.ndarray

    def __post_init__(self) -> None:
        for array in (self.elites, self.parents, self.from_first_parent, self.mutated):
            array.flags.writeable = False


def random_population(
    rng: np.random.Generator, population: int, genome_size: int, scale: float = 1.0
) -> np.ndarray:
    """Generation 0: ``population`` genomes of ``genome_size`` genes from ``U(-scale, scale)``.

    The paper starts from random weights; this is that start, as float32 ``(P, G)``.
    """
    _check_rng(rng)
    _check_count("population", population, low=1)
    _check_count("genome_size", genome_size, low=1)
    _check_scale("scale", scale)
    return rng.uniform(-scale, scale, size=(population, genome_size)).astype(GENOME_DTYPE)


def gene_pool_probabilities(fitness: np.ndarray) -> np.ndarray:
    """The chance of each agent being drawn from the gene pool, as float64 ``(P,)``.

    The paper adds each agent to the pool *fitness* times and draws from that list; here
    each agent is drawn with probability ``max(fitness, 0) / sum(max(fitness, 0))``. For
    integer fitness that is exactly the list's distribution; for fractional fitness the
    real value is the weight (the list would have to round it). Fitness below zero counts
    as zero. When no fitness is positive, the pool would be empty, so every agent is
    equally likely instead.

    Raises:
        ValueError: if ``fitness`` is not a non-empty 1-D array of finite numbers.
    """
    weights = np.maximum(_check_fitness(fitness), 0.0)
    top = weights.max()
    if top == 0.0:
        return np.full(weights.shape, 1.0 / weights.size)
    weights /= top  # keeps the sum finite even for huge fitness values
    return weights / weights.sum()


def draw_parents(fitness: np.ndarray, children: int, rng: np.random.Generator) -> np.ndarray:
    """Indices of two parents for each of ``children`` children, as int64 ``(children, 2)``.

    Every parent is an independent draw from the gene pool (with replacement, see
    :func:`gene_pool_probabilities`). The paper does not forbid drawing the same agent
    twice, and neither does a list-based pool, so a child may have one agent as both
    parents; it is then a copy of that agent up to mutation.
    """
    _check_rng(rng)
    _check_count("children", children, low=0)
    probabilities = gene_pool_probabilities(fitness)
    parents = rng.choice(probabilities.size, size=(children, 2), p=probabilities)
    return parents.astype(np.int64, copy=False)


def elite_indices(fitness: np.ndarray, elites: int) -> np.ndarray:
    """Indices of the ``elites`` fittest agents, fittest first, as int64 ``(elites,)``.

    Equal fitness keeps index order (the lower index is the fitter), so the choice is
    deterministic. Negative fitness ranks normally here: it only counts as zero in the pool.
    """
    values = _check_fitness(fitness)
    _check_count("elites", elites, low=0, high=values.size)
    return np.argsort(-values, kind="stable")[:elites].astype(np.int64)


def crossover(
    first: np.ndarray, second: np.ndarray, rng: np.random.Generator, rate: float = 0.5
) -> tuple[np.ndarray, np.ndarray]:
    """Uniform crossover of two equally shaped arrays of parent genomes.

    Each gene of each child comes from ``first`` with probability ``rate``, else from
    ``second``, independently of every other gene.

    Returns:
        The children (same shape and dtype as the parents) and the boolean mask of genes
        taken from ``first``.
    """
    _check_rng(rng)
    _check_rate("crossover_rate", rate)
    if first.shape != second.shape:
        raise ValueError(f"parents differ in shape: {first.shape} and {second.shape}")
    from_first = rng.random(first.shape) < rate
    return np.where(from_first, first, second), from_first


def mutate(
    children: np.ndarray, rng: np.random.Generator, rate: float = 0.05, scale: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """Mutation: each gene, with probability ``rate``, gets ``U(-scale, scale)`` added.

    Returns:
        The mutated copy of ``children`` (same dtype) and the boolean mask of mutated genes.
    """
    _check_rng(rng)
    _check_rate("mutation_rate", rate)
    _check_scale("mutation_scale", scale)
    mutated = rng.random(children.shape) < rate
    offspring = children.copy()
    offspring[mutated] += rng.uniform(-scale, scale, size=int(mutated.sum())).astype(children.dtype)
    return offspring, mutated


def next_generation(
    genomes: np.ndarray,
    fitness: np.ndarray,
    rng: np.random.Generator,
    *,
    elites: int = 2,
    crossover_rate: float = 0.5,
    mutation_rate: float = 0.05,
    mutation_scale: float = 1.0,
) -> tuple[np.ndarray, GenerationInfo]:
    """Breed the next generation from ``genomes`` and the ``fitness`` they earned.

    The new population has the same shape: first the ``elites`` fittest genomes, unchanged
    and fittest first, then ``P - elites`` children, each bred from two parents drawn from
    the gene pool by uniform crossover and then mutation. ``genomes`` is not modified.

    Args:
        genomes: float32 ``(P, G)``, finite; row ``i`` earned ``fitness[i]``.
        fitness: ``(P,)`` finite numbers.
        rng: the run's random generator.
        elites: how many of the fittest pass unchanged, in ``[0, P]``.
        crossover_rate: chance that a gene comes from the first parent, in ``[0, 1]``.
        mutation_rate: chance that a child's gene is mutated, in ``[0, 1]``.
        mutation_scale: a mutation adds ``U(-mutation_scale, mutation_scale)``, at least 0.

    Returns:
        The new float32 ``(P, G)`` population and the :class:`GenerationInfo` of its rows.

    Raises:
        ValueError: for a bad shape, dtype, non-finite value or out-of-range setting.
        TypeError: if ``rng`` is not a ``numpy.random.Generator``.
    """
    _check_genomes(genomes)
    _check_rng(rng)
    population = genomes.shape[0]
    values = _check_fitness(fitness)
    if values.size != population:
        raise ValueError(f"fitness has {values.size} values for {population} genomes")
    _check_count("elites", elites, low=0, high=population)
    _check_rate("crossover_rate", crossover_rate)
    _check_rate("mutation_rate", mutation_rate)
    _check_scale("mutation_scale", mutation_scale)

    kept = elite_indices(values, elites)
    parents = draw_parents(values, population - elites, rng)
    children, from_first = crossover(
        genomes[parents[:, 0]], genomes[parents[:, 1]], rng, crossover_rate
    )
    children, mutated = mutate(children, rng, mutation_rate, mutation_scale)
    info = GenerationInfo(
        elites=kept, parents=parents, from_first_parent=from_first, mutated=mutated
    )
    return np.concatenate([genomes[kept], children]), info


def _check_rng(rng: object) -> None:
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")


def _check_count(name: str, value: object, *, low: int, high: int | None = None) -> None:
    if not is_whole(value):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if value < low or (high is not None and value > high):
        accepted = f"at least {low}" if high is None else f"in [{low}, {high}]"
        raise ValueError(f"{name} must be {accepted}, got {value}")


def _check_rate(name: str, value: object) -> None:
    if not is_real(value) or not 0.0 <= value <= 1.0:
        raise ValueError(f"{name} must be a probability in [0, 1], got {value!r}")


#: Largest mutation and initial scale: a weight of that size already saturates tanh for
#: any input, and larger ones could drive float32 genes to infinity, which a run file
#: refuses to hold.
MAX_SCALE = 1e6


def _check_scale(name: str, value: object) -> None:
    if not is_real(value) or not (math.isfinite(value) and 0.0 <= value <= MAX_SCALE):
        raise ValueError(f"{name} must be a number from 0 to {MAX_SCALE:g}, got {value!r}")


def _check_genomes(genomes: object) -> None:
    if not isinstance(genomes, np.ndarray) or genomes.ndim != 2 or 0 in genomes.shape:
        shape = getattr(genomes, "shape", None)
        raise ValueError(f"genomes must be a non-empty (P, G) numpy array, got shape {shape}")
    if genomes.dtype != GENOME_DTYPE:
        raise ValueError(f"genomes must be float32, got {genomes.dtype}")
    if not np.isfinite(genomes).all():
        raise ValueError("genomes hold non-finite values (NaN or infinity)")


def _check_fitness(fitness: object) -> np.ndarray:
    """``fitness`` as a float64 copy, after checking it is 1-D, non-empty and finite."""
    try:
        values = np.array(fitness, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"fitness must be numbers: {exc}") from None
    if values.ndim != 1 or values.size == 0:
        raise ValueError(f"fitness must be a non-empty 1-D array, got shape {values.shape}")
    if not np.isfinite(values).all():
        bad = np.flatnonzero(~np.isfinite(values))
        raise ValueError(f"fitness must be finite; agents {bad[:10].tolist()} are not")
    return values
