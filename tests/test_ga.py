"""Tests of the genetic operators: upkeep, gene pool, crossover, mutation, determinism."""

from __future__ import annotations

import dataclasses
import math
from statistics import NormalDist

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gacar.ga import (
    GAConfig,
    crossover,
    draw_parents,
    elite_indices,
    gene_pool_probabilities,
    mutate,
    next_generation,
    random_population,
)

#: Chance that a correct implementation fails one statistical test.
ALPHA = 1e-6


def chi_square_critical(degrees: int, alpha: float = ALPHA) -> float:
    """Upper ``alpha`` quantile of the chi-square distribution (Wilson-Hilferty)."""
    z = NormalDist().inv_cdf(1.0 - alpha)
    h = 2.0 / (9.0 * degrees)
    return degrees * (1.0 - h + z * math.sqrt(h)) ** 3


def chi_square(counts: np.ndarray, probabilities: np.ndarray) -> tuple[float, int]:
    """Pearson's statistic and degrees of freedom over the categories expected to occur."""
    expected = probabilities * counts.sum()
    kept = expected > 0
    statistic = float((((counts - expected) ** 2)[kept] / expected[kept]).sum())
    return statistic, int(kept.sum()) - 1


def binomial_tolerance(p: float, n: int, alpha: float = ALPHA) -> float:
    """Half-width of a two-sided normal interval for a share of ``n`` trials."""
    return NormalDist().inv_cdf(1.0 - alpha / 2.0) * math.sqrt(p * (1.0 - p) / n)


def labelled_genomes(population: int, genome_size: int) -> np.ndarray:
    """Genomes whose every gene is the genome's own index, so a gene tells its parent."""
    return np.repeat(np.arange(population, dtype=np.float32)[:, None], genome_size, axis=1)


def rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


# --- the chi-square helper itself -------------------------------------------------------


@pytest.mark.parametrize(
    ("degrees", "alpha", "table"),
    [(10, 0.05, 18.307), (30, 0.01, 50.892), (100, 0.001, 149.449)],
)
def test_chi_square_critical_matches_tables(degrees: int, alpha: float, table: float) -> None:
    assert chi_square_critical(degrees, alpha) == pytest.approx(table, rel=5e-3)


# --- generation 0 -----------------------------------------------------------------------


def test_random_population_shape_dtype_and_range() -> None:
    genomes = random_population(rng(), 75, 47, scale=0.5)
    assert genomes.shape == (75, 47)
    assert genomes.dtype == np.float32
    assert np.abs(genomes).max() <= 0.5
    assert np.abs(genomes).max() > 0.45  # spread over the whole range, not a corner of it
    assert abs(float(genomes.mean())) < 0.05


def test_random_population_is_seeded() -> None:
    assert np.array_equal(random_population(rng(3), 5, 7), random_population(rng(3), 5, 7))
    assert not np.array_equal(random_population(rng(3), 5, 7), random_population(rng(4), 5, 7))


@pytest.mark.parametrize(
    ("population", "genome_size", "scale", "field"),
    [(0, 47, 1.0, "population"), (75, 0, 1.0, "genome_size"), (75, 47, -1.0, "scale")],
)
def test_random_population_rejects_bad_arguments(
    population: int, genome_size: int, scale: float, field: str
) -> None:
    with pytest.raises(ValueError, match=field):
        random_population(rng(), population, genome_size, scale)


# --- gene pool --------------------------------------------------------------------------


def test_gene_pool_equals_the_papers_list_for_integer_fitness() -> None:
    fitness = np.array([2, 8, 0, 5, 1])
    pool = np.repeat(np.arange(fitness.size), fitness)  # the paper: agent i added f_i times
    from_list = np.bincount(pool, minlength=fitness.size) / pool.size
    assert np.allclose(gene_pool_probabilities(fitness), from_list, rtol=0, atol=1e-15)


def test_gene_pool_counts_negative_fitness_as_zero() -> None:
    probabilities = gene_pool_probabilities(np.array([-5.0, 1.0, 3.0, -0.5]))
    assert probabilities.tolist() == [0.0, 0.25, 0.75, 0.0]


@pytest.mark.parametrize("fitness", [[0.0, 0.0, 0.0, 0.0], [-1.0, -2.0, 0.0, -3.0]])
def test_gene_pool_is_uniform_when_no_fitness_is_positive(fitness: list[float]) -> None:
    assert gene_pool_probabilities(np.array(fitness)).tolist() == [0.25] * 4


def test_gene_pool_handles_huge_fitness() -> None:
    probabilities = gene_pool_probabilities(np.array([1e308, 1e308, 0.0]))
    assert probabilities.tolist() == [0.5, 0.5, 0.0]


@given(arrays(np.float64, st.integers(1, 30), elements=st.floats(-1e6, 1e6)))
@settings(max_examples=200, deadline=None)
def test_gene_pool_probabilities_are_a_distribution(fitness: np.ndarray) -> None:
    probabilities = gene_pool_probabilities(fitness)
    assert probabilities.sum() == pytest.approx(1.0)
    assert (probabilities >= 0).all()
    if (fitness > 0).any():
        assert (probabilities[fitness <= 0] == 0).all()
        best = fitness.argmax()
        assert np.allclose(probabilities * fitness[best], fitness.clip(0) * probabilities[best])


@pytest.mark.parametrize(
    "fitness", [[1.0, float("nan")], [float("inf"), 1.0], [], [[1.0, 2.0]], ["a", "b"]]
)
def test_gene_pool_rejects_bad_fitness(fitness: list) -> None:
    with pytest.raises(ValueError, match="fitness"):
        gene_pool_probabilities(np.array(fitness, dtype=object))


def test_selection_frequencies_follow_fitness() -> None:
    fitness = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 10.0, 0.5, -3.0, 7.25, 1.0])
    parents = draw_parents(fitness, 100_000, rng(11))
    assert parents.shape == (100_000, 2)
    assert parents.dtype == np.int64
    counts = np.bincount(parents.ravel(), minlength=fitness.size)
    assert counts[fitness <= 0].sum() == 0
    statistic, degrees = chi_square(counts, gene_pool_probabilities(fitness))
    assert statistic < chi_square_critical(degrees)


def test_selection_is_uniform_when_every_fitness_is_zero() -> None:
    counts = np.bincount(draw_parents(np.zeros(20), 50_000, rng(5)).ravel(), minlength=20)
    statistic, degrees = chi_square(counts, np.full(20, 1 / 20))
    assert statistic < chi_square_critical(degrees)


def test_the_two_parents_are_independent_draws() -> None:
    fitness = np.array([1.0, 2.0, 3.0, 4.0])
    parents = draw_parents(fitness, 100_000, rng(8))
    pairs = np.bincount(parents[:, 0] * 4 + parents[:, 1], minlength=16)
    probabilities = gene_pool_probabilities(fitness)
    statistic, degrees = chi_square(pairs, np.outer(probabilities, probabilities).ravel())
    assert statistic < chi_square_critical(degrees)
    assert (parents[:, 0] == parents[:, 1]).any()  # self-pairing is allowed


# --- population upkeep ------------------------------------------------------------------


def test_elites_are_the_fittest_first_and_pass_bit_for_bit() -> None:
    genomes = random_population(rng(1), 30, 47)
    genomes[4, 0] = -0.0  # a bit pattern that a float comparison would not see change
    fitness = rng(2).normal(size=30)
    fitness[4] = 100.0
    new, info = next_generation(genomes, fitness, rng(3), elites=5, mutation_rate=1.0)
    order = np.argsort(fitness)[::-1][:5]
    assert info.elites.tolist() == order.tolist()
    assert np.array_equal(new[:5].view(np.uint32), genomes[order].view(np.uint32))
    assert new.shape == (30, 47)
    assert info.mutated.shape == (25, 47)
    assert info.mutated.all()


def test_elite_ties_keep_index_order() -> None:
    assert elite_indices(np.array([1.0, 3.0, 3.0, 2.0, 3.0]), 4).tolist() == [1, 2, 4, 3]


def test_negative_fitness_elites_rank_normally() -> None:
    assert elite_indices(np.array([-5.0, -1.0, -3.0]), 2).tolist() == [1, 2]


@pytest.mark.parametrize("elites", [0, 1, 2, 10])
def test_population_size_is_kept_for_any_number_of_elites(elites: int) -> None:
    genomes = random_population(rng(), 10, 6)
    new, info = next_generation(genomes, np.arange(10.0), rng(1), elites=elites)
    assert new.shape == genomes.shape
    assert new.dtype == np.float32
    assert info.parents.shape == (10 - elites, 2)
    assert info.from_first_parent.shape == info.mutated.shape == (10 - elites, 6)
    assert np.array_equal(new[:elites], genomes[::-1][:elites])


def test_next_generation_leaves_its_inputs_alone() -> None:
    genomes = random_population(rng(), 10, 6)
    fitness = np.arange(10.0)
    before = (genomes.copy(), fitness.copy())
    next_generation(genomes, fitness, rng(1), mutation_rate=1.0)
    assert np.array_equal(genomes, before[0])
    assert np.array_equal(fitness, before[1])


def test_generation_info_is_read_only() -> None:
    _, info = next_generation(random_population(rng(), 6, 4), np.ones(6), rng(1))
    with pytest.raises(ValueError, match="read-only"):
        info.parents[0, 0] = 3


# --- parents come from the genomes their fitness belongs to -----------------------------


def test_children_descend_from_the_genomes_that_earned_the_fitness() -> None:
    population, genome_size = 200, 25
    genomes = labelled_genomes(population, genome_size)
    fitness = np.zeros(population)
    fitness[[3, 17, 31]] = [1.0, 2.0, 5.0]
    order = rng(9).permutation(population)  # shuffle genomes and fitness together
    genomes, fitness = genomes[order], fitness[order]
    new, _ = next_generation(genomes, fitness, rng(10), elites=0, mutation_rate=0.0)
    assert set(np.unique(new).tolist()) == {3.0, 17.0, 31.0}
    # A child's first gene is one draw from the gene pool: labels 3, 17, 31 as 1 : 2 : 5.
    counts = np.array([(new[:, 0] == label).sum() for label in (3.0, 17.0, 31.0)])
    statistic, degrees = chi_square(counts, np.array([1.0, 2.0, 5.0]) / 8.0)
    assert statistic < chi_square_critical(degrees)


def test_child_genes_come_from_its_recorded_parents() -> None:
    genomes = labelled_genomes(12, 30)
    new, info = next_generation(
        genomes, np.arange(12.0), rng(4), elites=2, mutation_rate=0.0, crossover_rate=0.5
    )
    first, second = genomes[info.parents[:, 0]], genomes[info.parents[:, 1]]
    assert np.array_equal(new[2:], np.where(info.from_first_parent, first, second))


# --- crossover --------------------------------------------------------------------------


@pytest.mark.parametrize("rate", [0.5, 0.8])
def test_crossover_takes_each_gene_from_the_first_parent_at_the_rate(rate: float) -> None:
    population, genome_size = 400, 500
    genomes = labelled_genomes(population, genome_size)
    new, info = next_generation(
        genomes,
        np.ones(population),
        rng(12),
        elites=0,
        crossover_rate=rate,
        mutation_rate=0.0,
    )
    distinct = info.parents[:, 0] != info.parents[:, 1]
    children = new[distinct]
    first = info.parents[distinct, 0, None].astype(np.float32)
    second = info.parents[distinct, 1, None].astype(np.float32)
    assert ((children == first) | (children == second)).all()
    from_first = children == first
    n = from_first.size
    assert abs(from_first.mean() - rate) < binomial_tolerance(rate, n)
    # Per gene, not per child or per position: every child and every position mixes.
    per_child = from_first.mean(axis=1)
    per_position = from_first.mean(axis=0)
    assert np.abs(per_child - rate).max() < binomial_tolerance(rate, genome_size, 1e-3 / n)
    assert np.abs(per_position - rate).max() < binomial_tolerance(rate, children.shape[0], 1e-3 / n)


@pytest.mark.parametrize(("rate", "expected"), [(0.0, "second"), (1.0, "first")])
def test_crossover_rate_extremes_copy_one_parent(rate: float, expected: str) -> None:
    first, second = np.zeros((3, 8), np.float32), np.ones((3, 8), np.float32)
    child, from_first = crossover(first, second, rng(), rate)
    assert np.array_equal(child, first if expected == "first" else second)
    assert from_first.all() == (expected == "first")


def test_crossover_rejects_mismatched_parents() -> None:
    with pytest.raises(ValueError, match="shape"):
        crossover(np.zeros((2, 3), np.float32), np.zeros((2, 4), np.float32), rng())


# --- mutation ---------------------------------------------------------------------------


#: Largest rounding error of ``float32(old + delta)`` for ``|old| + |delta|`` below 8.
ROUNDING = float(np.spacing(np.float32(8.0)))


def test_mutation_adds_uniform_offsets_to_five_percent_of_genes() -> None:
    """The paper adds U(-1, 1) to a mutated gene, keeping its old value underneath: on
    genes spread over [-5, 5], the change of a mutated gene is uniform on [-1, 1] and
    independent of the old value (replacing the gene by U(-1, 1) would change it by
    ``U - old``, mostly beyond 1 and against the old value)."""
    population, genome_size = 400, 500
    genomes = rng(12).uniform(-5.0, 5.0, (population, genome_size)).astype(np.float32)
    new, info = next_generation(genomes, np.ones(population), rng(13), elites=0)
    # Each child gene before mutation: its parent's, as GenerationInfo says.
    first, second = genomes[info.parents[:, 0]], genomes[info.parents[:, 1]]
    before = np.where(info.from_first_parent, first, second)
    assert np.array_equal(new[~info.mutated], before[~info.mutated])
    n = info.mutated.size
    assert abs(info.mutated.mean() - 0.05) < binomial_tolerance(0.05, n)
    per_child = info.mutated.mean(axis=1)
    assert np.abs(per_child - 0.05).max() < binomial_tolerance(0.05, genome_size, 1e-3 / n)
    old = before[info.mutated].astype(np.float64)
    delta = new[info.mutated].astype(np.float64) - old
    assert np.abs(delta).max() <= 1.0 + ROUNDING
    # U(-1, 1): ten equal bins, and both signs.
    counts = np.histogram(delta, bins=10, range=(-1.0 - ROUNDING, 1.0 + ROUNDING))[0]
    statistic, degrees = chi_square(counts, np.full(10, 0.1))
    assert statistic < chi_square_critical(degrees)
    # Added to the old value, not drawn in its place: the change ignores the old value.
    z = NormalDist().inv_cdf(1.0 - ALPHA / 2.0)
    assert abs(np.corrcoef(old, delta)[0, 1]) < z / math.sqrt(delta.size)


def test_mutation_scale_bounds_the_offsets() -> None:
    children = rng(15).uniform(-3.0, 3.0, (200, 100)).astype(np.float32)
    mutated, mask = mutate(children, rng(14), rate=0.5, scale=0.25)
    delta = mutated.astype(np.float64) - children
    assert np.abs(delta).max() <= 0.25 + ROUNDING
    assert np.abs(delta).max() > 0.24
    assert not delta[~mask].any()
    assert (delta[mask] != 0).mean() > 0.999  # a tiny offset may round away
    assert np.array_equal(children, rng(15).uniform(-3.0, 3.0, (200, 100)).astype(np.float32))


def test_mutation_rate_zero_changes_nothing() -> None:
    children = random_population(rng(), 10, 10)
    mutated, mask = mutate(children, rng(1), rate=0.0)
    assert np.array_equal(mutated, children)
    assert not mask.any()


# --- determinism ------------------------------------------------------------------------


def test_same_seed_gives_the_same_generation() -> None:
    genomes = random_population(rng(), 75, 47)
    fitness = rng(1).uniform(-5, 20, size=75)
    first, first_info = next_generation(genomes, fitness, rng(42))
    again, again_info = next_generation(genomes, fitness, rng(42))
    assert np.array_equal(first.view(np.uint32), again.view(np.uint32))
    for field in dataclasses.fields(first_info):
        assert np.array_equal(getattr(first_info, field.name), getattr(again_info, field.name))
    other, _ = next_generation(genomes, fitness, rng(43))
    assert not np.array_equal(first, other)


# --- bad arguments ----------------------------------------------------------------------


def _good() -> dict:
    return {
        "genomes": random_population(rng(), 6, 4),
        "fitness": np.arange(6.0),
        "rng": rng(),
    }


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"genomes": np.zeros((6, 4))}, "float32"),
        ({"genomes": np.zeros(6, np.float32)}, r"\(P, G\)"),
        ({"genomes": np.zeros((0, 4), np.float32)}, r"\(P, G\)"),
        ({"genomes": [[0.0] * 4] * 6}, r"\(P, G\)"),
        ({"genomes": np.full((6, 4), np.nan, np.float32)}, "non-finite"),
        ({"fitness": np.arange(5.0)}, "5 values for 6 genomes"),
        ({"fitness": np.array([1, 2, 3, 4, 5, np.inf])}, "finite"),
        ({"elites": 7}, r"elites must be in \[0, 6\]"),
        ({"elites": -1}, "elites"),
        ({"elites": 1.5}, "elites must be an integer"),
        ({"elites": True}, "elites must be an integer"),
        ({"crossover_rate": 1.5}, "crossover_rate"),
        ({"crossover_rate": float("nan")}, "crossover_rate"),
        ({"mutation_rate": -0.1}, "mutation_rate"),
        ({"mutation_rate": "0.05"}, "mutation_rate"),
        ({"mutation_scale": -1.0}, "mutation_scale"),
        ({"mutation_scale": float("inf")}, "mutation_scale"),
    ],
)
def test_next_generation_rejects_bad_arguments(change: dict, message: str) -> None:
    arguments = {**_good(), **change}
    with pytest.raises(ValueError, match=message):
        next_generation(
            arguments.pop("genomes"), arguments.pop("fitness"), arguments.pop("rng"), **arguments
        )


def test_next_generation_wants_a_generator() -> None:
    with pytest.raises(TypeError, match="Generator"):
        next_generation(_good()["genomes"], np.arange(6.0), 42)  # type: ignore[arg-type]


# --- configuration ----------------------------------------------------------------------


def test_config_defaults_are_the_papers() -> None:
    assert dataclasses.asdict(GAConfig()) == {
        "population": 75,
        "elites": 2,
        "crossover_rate": 0.5,
        "mutation_rate": 0.05,
        "mutation_scale": 1.0,
        "init_scale": 1.0,
    }


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"population": 0}, "population must be at least 1"),
        ({"population": 7.0}, "population must be an integer"),
        ({"elites": 76}, r"elites must be in \[0, 75\]"),
        ({"population": 3, "elites": 4}, r"elites must be in \[0, 3\]"),
        ({"crossover_rate": -0.5}, r"crossover_rate must be a probability in \[0, 1\]"),
        ({"mutation_rate": 2}, r"mutation_rate must be a probability in \[0, 1\]"),
        ({"mutation_scale": -0.1}, "mutation_scale must be a number from 0 to 1e"),
        ({"init_scale": float("nan")}, "init_scale must be a number from 0 to 1e"),
        ({"init_scale": 1e308}, r"init_scale must be a number from 0 to 1e\+06, got 1e\+308"),
    ],
)
def test_config_rejects_bad_fields(change: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        GAConfig(**change)


def test_config_is_frozen() -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        GAConfig().elites = 3  # type: ignore[misc]


def test_config_runs_the_operators_with_its_settings() -> None:
    config = GAConfig(population=8, elites=3, mutation_rate=0.0, init_scale=0.1)
    genomes = config.random_population(rng(1), 5)
    assert genomes.shape == (8, 5)
    assert np.abs(genomes).max() <= 0.1
    fitness = np.arange(8.0)
    new, info = config.next_generation(genomes, fitness, rng(2))
    expected, _ = next_generation(genomes, fitness, rng(2), elites=3, mutation_rate=0.0)
    assert np.array_equal(new, expected)
    assert info.elites.tolist() == [7, 6, 5]
    assert not info.mutated.any()


def test_config_checks_the_population_size() -> None:
    with pytest.raises(ValueError, match="population=75"):
        GAConfig().next_generation(random_population(rng(), 10, 4), np.ones(10), rng())
