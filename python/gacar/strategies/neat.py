"""NEAT (neat-python) growing graph networks: its genomes, speciation and reproduction.

neat-python does the evolution (``neat.Population`` and its parts, configured by an INI
file, :data:`gacar.strategies.NEAT_DEFAULT_CONFIG` by default); this class gives it the
ask/tell seam of :class:`gacar.strategies.Strategy`. Each generation's genomes are
compiled for the core (:mod:`gacar.strategies.neat_graph`), which drives them all in
Rust. neat-python draws from Python's global ``random``; the strategy keeps a generator
state of its own and swaps it in around every call into neat-python, so that other users
of ``random`` do not change its course. Its state is plain data: the config text, every
genome's nodes and connections (keys, weights, enabled flags, innovation numbers; one
list of values per gene, in the order ``gene_fields`` names), species, counters,
innovation records, the current genomes' parents and the random state (a run file's
records leave the config text out: the run header holds it once). A saved state is
checked whole before neat-python sees any of it (:func:`check_state`: every field's type
and range, gene values finite, keys unique, every connection's nodes there, species a
partition of the genomes, the random state within its generator's domain), and one whose
genome count or counters would breed a generation of the wrong size is refused
(:func:`_check_counts`). Whatever neat-python still raises inside tell is one
:class:`~gacar.strategies.LibraryError` line naming the generation.

neat-python 2 breeds exactly ``pop_size`` genomes a generation; a config whose species
cannot all get ``min_species_size`` of them stops the run with one
:class:`NeatConfigError` line.
"""

from __future__ import annotations

import contextlib
import functools
import random
from collections.abc import Iterator
from itertools import count
from pathlib import Path
from typing import Any

import neat
import numpy as np

from gacar import _core
from gacar.inputs import read_input
from gacar.runs.codec import MAX_TEXT
from gacar.strategies import (
    NEAT_DEFAULT_CONFIG,
    check_count,
    check_fitness,
    check_list,
    check_mapping,
    check_python_random,
    check_real,
    field_error,
    library_errors,
)
from gacar.strategies.neat_config import MAX_GENE_VALUE, NeatConfigError, load_config
from gacar.strategies.neat_graph import compile_population


def _peek(owner: Any, name: str) -> int:
    """The next value of the ``itertools.count`` at ``owner.name``, left to give it."""
    value = next(getattr(owner, name))
    setattr(owner, name, count(value))
    return value


#: A gene's attributes, as a state lists them: a fixed order, one list per gene.
Fields = dict[str, list[str]]


def _fields(config: neat.Config) -> Fields:
    """The attributes of node and connection genes: what a new gene sets (its key, and a
    connection's innovation number), then its evolving attributes, in neat-python's
    order."""
    genome_config = config.genome_config
    kinds = {
        "node": genome_config.node_gene_type(0),
        "connection": genome_config.connection_gene_type((-1, 0), 0),
    }
    return {
        name: [*vars(gene), *(a.name for a in type(gene)._gene_attributes)]
        for name, gene in kinds.items()
    }


def _gene_state(gene: Any, fields: list[str]) -> list[Any]:
    state = vars(gene)
    if sorted(state) != sorted(fields):
        raise ValueError(f"a gene with attributes {sorted(state)}, not {sorted(fields)}")
    row = [state[f] for f in fields]
    return [list(v) if isinstance(v, tuple) else v for v in row]


def _genome_state(genome: Any, fields: Fields) -> dict[str, Any]:
    return {
        "key": genome.key,
        "fitness": genome.fitness,
        "nodes": [_gene_state(g, fields["node"]) for g in genome.nodes.values()],
        "connections": [_gene_state(g, fields["connection"]) for g in genome.connections.values()],
    }


def _gene(kind: type, row: list[Any], fields: list[str]) -> Any:
    if len(row) != len(fields):
        raise ValueError(f"a gene of {len(row)} values, not {len(fields)}")
    gene = kind.__new__(kind)
    vars(gene).update(zip(fields, row, strict=True))
    if isinstance(gene.key, list):
        gene.key = tuple(gene.key)
    return gene


def _genome(config: neat.Config, state: dict[str, Any], fields: Fields) -> Any:
    genome_config = config.genome_config
    genome = config.genome_type(state["key"])
    genome.fitness = state["fitness"]
    for node in state["nodes"]:
        gene = _gene(genome_config.node_gene_type, node, fields["node"])
        genome.nodes[gene.key] = gene
    for connection in state["connections"]:
        gene = _gene(genome_config.connection_gene_type, connection, fields["connection"])
        genome.connections[gene.key] = gene
    return genome


def _representative(
    config: neat.Config, population: dict[int, Any], saved: dict, fields: Fields
) -> Any:
    """A species' representative: the population's own genome when it is one of them (as
    neat-python picks it after speciating), else a genome of its own."""
    member = population.get(saved["key"])
    if member is not None and _genome_state(member, fields) == saved:
        return member
    return _genome(config, saved, fields)


class NEAT:
    """NEAT under the INI ``config`` text (default: the shipped
    :data:`gacar.strategies.NEAT_DEFAULT_CONFIG`), its draws fixed by ``seed`` (a
    ``seed`` key in the config's [NEAT] section, neat-python's own, reseeds them when
    the population is made)."""

    def __init__(self, config: str | None = None, seed: int = 0) -> None:
        self._text = NEAT_DEFAULT_CONFIG.read_text() if config is None else config
        self._config = load_config(self._text)
        self._random = random.Random(seed).getstate()
        with self._draws(), library_errors("neat-python cannot make the first generation"):
            self._population = neat.Population(self._config)
        self._asked: _core.Graphs | None = None

    @staticmethod
    @functools.lru_cache(maxsize=8)
    def config_of(text: str | None = None) -> neat.Config:
        """neat-python's config of INI ``text`` (None: the shipped one), checked as
        :func:`load_config` does; the same text gives the same object (read it, do not
        change it: a strategy makes its own)."""
        return load_config(NEAT_DEFAULT_CONFIG.read_text() if text is None else text)

    @classmethod
    def read_config(cls, path: str | Path) -> str:
        """The text of the NEAT config file at ``path``, checked (errors name the file)."""
        # A regular file of at most what a run header holds in one text (no FIFO waits).
        raw = read_input(path, "NEAT config", NeatConfigError, MAX_TEXT)
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise NeatConfigError(f"{path}: cannot read the NEAT config ({exc})") from None
        try:
            cls.config_of(text)
        except NeatConfigError as exc:
            raise NeatConfigError(str(exc).replace("NEAT config", str(path), 1)) from None
        return text

    def settings(self) -> dict[str, Any]:
        """What the strategy was made with: its config text."""
        return {"config": self._text}

    @contextlib.contextmanager
    def _draws(self) -> Iterator[None]:
        """Python's ``random`` holding this strategy's state while neat-python draws."""
        outside = random.getstate()
        random.setstate(self._random)
        try:
            yield
        finally:
            self._random = random.getstate()
            random.setstate(outside)

    @property
    def config(self) -> neat.Config:
        """neat-python's config."""
        return self._config

    @property
    def generation(self) -> int:
        """Generations told so far."""
        return self._population.generation

    def genomes(self) -> list[Any]:
        """This generation's neat-python genomes, in the order :meth:`ask` drives them."""
        return list(self._population.population.values())

    def ask(self) -> _core.Graphs:
        """This generation's networks, compiled for the core."""
        if self._asked is None:
            self._asked = compile_population(self.genomes(), self._config)
        return self._asked

    def tell(self, fitness: np.ndarray) -> None:
        """Fitness of the asked genomes, in order (higher is better): neat-python then
        reproduces and speciates, one generation of ``Population.run``."""
        if self._asked is None:
            raise RuntimeError("tell comes after ask")
        genomes = self.genomes()
        values = check_fitness(fitness, len(genomes))

        def assign(pairs: list[tuple[int, Any]], _config: neat.Config) -> None:
            for (_, genome), value in zip(pairs, values, strict=True):
                genome.fitness = float(value)

        generation = self.generation
        with self._draws(), library_errors(f"neat-python cannot breed generation {generation + 1}"):
            try:
                self._population.run(assign, 1)
            except RecursionError:
                raise
            except RuntimeError as exc:  # neat-python's settings conflicts, found mid-run
                raise NeatConfigError(
                    f"neat-python cannot breed generation {generation + 1}: {exc} (raise "
                    "pop_size or compatibility_threshold, or lower min_species_size or elitism)"
                ) from None
            except neat.population.CompleteExtinctionException:
                raise NeatConfigError(
                    f"every species went extinct after generation {generation} and the "
                    "NEAT config's [NEAT] reset_on_extinction is false: there is nothing to "
                    "breed (set it to true, or raise [DefaultStagnation] max_stagnation)"
                ) from None
        self._asked = None

    def state(self) -> dict[str, Any]:
        """Config text, genomes, species, counters, innovations and random state, as plain
        data, taken between generations."""
        if self._asked is not None:
            raise RuntimeError("state is taken between generations: tell the asked genomes first")
        pop = self._population
        species = pop.species
        reproduction = pop.reproduction
        tracker = reproduction.innovation_tracker
        version, words, gauss = self._random
        best = pop.best_genome
        node_indexer = self._config.genome_config.node_indexer
        fields = _fields(self._config)
        return {
            "strategy": "neat",
            "config": self._text,
            "generation": pop.generation,
            "gene_fields": fields,
            "genomes": [_genome_state(g, fields) for g in pop.population.values()],
            # The best genome is often an elite of the population itself, the same object
            # (re-scored when it is driven again): then it is kept as that member.
            "best": None
            if best is None
            else {"member": best.key}
            if best is pop.population.get(best.key)
            else _genome_state(best, fields),
            "species": [
                {
                    "key": s.key,
                    "created": s.created,
                    "last_improved": s.last_improved,
                    "representative": _genome_state(s.representative, fields),
                    "members": list(s.members),
                    "fitness": s.fitness,
                    "adjusted_fitness": s.adjusted_fitness,
                    "fitness_history": list(s.fitness_history),
                }
                for s in species.species.values()
            ],
            "genome_to_species": [[g, s] for g, s in species.genome_to_species.items()],
            "next_species": _peek(species, "indexer"),
            "next_genome": _peek(reproduction, "genome_indexer"),
            "next_node": None
            if node_indexer is None
            else _peek(self._config.genome_config, "node_indexer"),
            # neat-python only writes the ancestry (it steers nothing) and keeps it for
            # every genome ever made: the state keeps the current genomes' parents.
            "ancestors": [
                [g, list(reproduction.ancestors[g])]
                for g in pop.population
                if g in reproduction.ancestors
            ],
            "innovations": {
                "counter": tracker.global_counter,
                "generation": [[*k, v] for k, v in tracker.generation_innovations.items()],
            },
            "random": {"version": version, "words": list(words), "gauss": gauss},
        }

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> NEAT:
        """The strategy ``state`` came from: neat-python's objects rebuilt from its
        config, then filled with the saved genomes, species and counters."""
        if not isinstance(state, dict) or state.get("strategy") != "neat":
            strategy = state.get("strategy") if isinstance(state, dict) else None
            raise ValueError(f"not a NEAT state: strategy {strategy!r}")
        check_mapping(state, "state", STATE_KEYS)
        if not isinstance(state["config"], str):
            raise field_error("config", "must be the NEAT config's text")
        strategy = cls(state["config"])
        config = strategy._config
        check_state(state, config)
        pop = strategy._population
        fields = state["gene_fields"]
        pop.population = {g["key"]: _genome(config, g, fields) for g in state["genomes"]}
        pop.generation = state["generation"]
        best = state["best"]
        if best is None or set(best) == {"member"}:
            pop.best_genome = None if best is None else pop.population[best["member"]]
        else:
            pop.best_genome = _genome(config, best, fields)
        species = pop.species
        species.species = {}
        for saved in state["species"]:
            s = neat.species.Species(saved["key"], saved["created"])
            s.last_improved = saved["last_improved"]
            s.representative = _representative(
                config, pop.population, saved["representative"], fields
            )
            s.members = {k: pop.population[k] for k in saved["members"]}
            s.fitness = saved["fitness"]
            s.adjusted_fitness = saved["adjusted_fitness"]
            s.fitness_history = list(saved["fitness_history"])
            species.species[s.key] = s
        species.genome_to_species = {g: s for g, s in state["genome_to_species"]}
        species.indexer = count(state["next_species"])
        reproduction = pop.reproduction
        reproduction.genome_indexer = count(state["next_genome"])
        reproduction.ancestors = {g: tuple(p) for g, p in state["ancestors"]}
        genome_config = config.genome_config
        genome_config.node_indexer = (
            None if state["next_node"] is None else count(state["next_node"])
        )
        tracker = reproduction.innovation_tracker
        tracker.global_counter = state["innovations"]["counter"]
        tracker.generation_innovations = {
            tuple(row[:-1]): row[-1] for row in state["innovations"]["generation"]
        }
        saved = state["random"]
        strategy._random = (saved["version"], tuple(saved["words"]), saved["gauss"])
        random.Random().setstate(strategy._random)  # a damaged state fails here, not later
        _check_counts(strategy, len(state["genomes"]))
        return strategy


def _check_counts(strategy: NEAT, saved: int) -> None:
    """Refuses a restored state that neat-python would go on from into generations a run
    file cannot hold (``saved`` genomes listed): other than ``pop_size`` genomes, or a
    counter that would give a new genome, species, node or connection a number already
    taken (a genome of a taken key replaces its elder, and the generation is short)."""
    pop = strategy._population
    size = strategy._config.pop_size
    if saved != size or len(pop.population) != size:
        raise ValueError(
            f"it holds {saved} genomes ({len(pop.population)} keys), not the NEAT config's "
            f"pop_size {size}"
        )
    genomes = [*pop.population.values(), *(s.representative for s in pop.species.species.values())]
    if pop.best_genome is not None:
        genomes.append(pop.best_genome)
    reproduction = pop.reproduction
    taken = {
        "next_genome": (_peek(reproduction, "genome_indexer"), max(g.key for g in genomes)),
        "next_species": (_peek(pop.species, "indexer"), max(pop.species.species, default=0)),
    }
    indexer = strategy._config.genome_config.node_indexer
    if indexer is not None:
        nodes = max((k for g in genomes for k in g.nodes), default=-1)
        taken["next_node"] = (_peek(strategy._config.genome_config, "node_indexer"), nodes)
    for name, (value, highest) in taken.items():
        if not value > highest:
            raise ValueError(f"its {name} {value!r} is not past the {highest!r} already taken")
    counter = reproduction.innovation_tracker.global_counter
    innovations = [c.innovation for g in genomes for c in g.connections.values()]
    if not counter >= max(innovations, default=0):
        raise ValueError(
            f"its innovation counter {counter!r} is below the innovation {max(innovations)!r} "
            "already taken"
        )


#: The keys of a NEAT state, as :meth:`NEAT.state` writes them.
STATE_KEYS = (
    "strategy",
    "config",
    "generation",
    "gene_fields",
    "genomes",
    "best",
    "species",
    "genome_to_species",
    "next_species",
    "next_genome",
    "next_node",
    "ancestors",
    "innovations",
    "random",
)
GENOME_KEYS = ("key", "fitness", "nodes", "connections")
SPECIES_KEYS = (
    "key",
    "created",
    "last_improved",
    "representative",
    "members",
    "fitness",
    "adjusted_fitness",
    "fitness_history",
)
#: The structural mutations neat-python's innovation tracker numbers.
MUTATIONS = ("add_connection", "add_node_in", "add_node_out", "initial_connection")
#: Largest counter a state may hold (keys, generations, innovation numbers).
MAX_COUNTER = 2**63 - 1


class _Genes:
    """How each value of a gene's row is checked under a config: the key, a
    connection's innovation number, then each attribute by its kind (float: a finite
    number within +-:data:`MAX_GENE_VALUE`; bool; string: one of its options)."""

    def __init__(self, config: neat.Config, fields: Fields) -> None:
        genome_config = config.genome_config
        self.inputs = set(genome_config.input_keys)
        self.outputs = list(genome_config.output_keys)
        self.fields = fields
        self.kinds: dict[str, dict[str, Any]] = {}
        for name, kind in (
            ("node", genome_config.node_gene_type),
            ("connection", genome_config.connection_gene_type),
        ):
            kinds: dict[str, Any] = {}
            for attribute in kind._gene_attributes:
                if hasattr(attribute, "min_value_name"):
                    kinds[attribute.name] = "float"
                elif hasattr(attribute, "options_name"):
                    options = list(getattr(genome_config, attribute.options_name) or [])
                    default = getattr(genome_config, attribute.default_name)
                    kinds[attribute.name] = {*options, default} - {"random", "none", None}
                else:
                    kinds[attribute.name] = "bool"
            self.kinds[name] = kinds

    def check_value(self, kind: str, field: str, value: Any, path: str) -> None:
        what = self.kinds[kind].get(field)
        if what == "float":
            check_real(value, path, -MAX_GENE_VALUE, MAX_GENE_VALUE)
        elif what == "bool":
            if type(value) is not bool:
                raise field_error(path, f"must be true or false, got {type(value).__name__}")
        elif isinstance(what, set):
            if type(value) is not str or value not in what:
                raise field_error(path, f"must be one of {', '.join(sorted(what))}")
        else:
            raise field_error(path, f"is of a gene field {field!r} this gacar does not check")


def _check_genome(saved: Any, path: str, genes: _Genes, scored: bool = False) -> int:
    """A saved genome: its key, fitness (None or a finite number; ``scored``: a number),
    nodes (unique keys from 0, every output there) and connections (unique pairs of an
    input or node to a node, innovation numbers from 1). Gives its key."""
    check_mapping(saved, path, GENOME_KEYS)
    key = check_count(saved["key"], f"{path}.key", 0, MAX_COUNTER)
    if saved["fitness"] is not None or scored:
        check_real(saved["fitness"], f"{path}.fitness")
    fields = genes.fields
    nodes: set[int] = set()
    for i, row in enumerate(check_list(saved["nodes"], f"{path}.nodes")):
        where = f"{path}.nodes[{i}]"
        check_list(row, where, len(fields["node"]))
        for field, value in zip(fields["node"], row, strict=True):
            if field == "key":
                node = check_count(value, f"{where}[0]", 0, MAX_COUNTER)
                if node in nodes:
                    raise field_error(f"{where}[0]", f"repeats node {node}")
                nodes.add(node)
            else:
                genes.check_value("node", field, value, f"{where}[{fields['node'].index(field)}]")
    missing = [o for o in genes.outputs if o not in nodes]
    if missing:
        raise field_error(f"{path}.nodes", f"lack output node {missing[0]}")
    links: set[tuple[int, int]] = set()
    for i, row in enumerate(check_list(saved["connections"], f"{path}.connections")):
        where = f"{path}.connections[{i}]"
        check_list(row, where, len(fields["connection"]))
        for j, (field, value) in enumerate(zip(fields["connection"], row, strict=True)):
            if field == "key":
                pair = check_list(value, f"{where}[{j}]", 2)
                source = pair[0]
                if type(source) is not int or (source not in genes.inputs and source not in nodes):
                    raise field_error(
                        f"{where}[{j}]", f"reads {_shown(source)}, not an input or node"
                    )
                if type(pair[1]) is not int or pair[1] not in nodes:
                    raise field_error(f"{where}[{j}]", f"feeds {_shown(pair[1])}, not a node")
                link = (source, pair[1])
                if link in links:
                    raise field_error(f"{where}[{j}]", f"repeats the connection {link}")
                links.add(link)
            elif field == "innovation":
                check_count(value, f"{where}[{j}]", 1, MAX_COUNTER)
            else:
                genes.check_value("connection", field, value, f"{where}[{j}]")
    return key


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else f"a {type(value).__name__}"


def check_state(state: dict, config: neat.Config) -> None:
    """Every field of NEAT ``state`` checked in one pass under ``config`` (a
    ``ValueError`` naming the first bad one's path), before neat-python sees it: its
    genes as :class:`_Genes` says, genome keys unique, the best a member or a scored
    genome, species of unique keys and counters up to the generation whose members
    partition the genomes (as ``genome_to_species`` says), the next numbers and the
    innovation records whole numbers, ancestors of current genomes, and the random state
    within its generator's domain. Whether the counters are past every number taken and
    the genomes number ``pop_size`` is :func:`_check_counts`'s, on the restored
    objects."""
    generation = check_count(state["generation"], "generation", 0, MAX_COUNTER)
    if state["gene_fields"] != _fields(config):
        raise field_error("gene_fields", f"must be this neat-python's, {_fields(config)}")
    genes = _Genes(config, _fields(config))
    keys: set[int] = set()
    for i, saved in enumerate(check_list(state["genomes"], "genomes")):
        key = _check_genome(saved, f"genomes[{i}]", genes)
        if key in keys:
            raise field_error(f"genomes[{i}].key", f"repeats genome {key}")
        keys.add(key)
    best = state["best"]
    if type(best) is dict and set(best) == {"member"}:
        if type(best["member"]) is not int or best["member"] not in keys:
            raise field_error("best.member", "must be the key of one of the genomes")
    elif best is not None:
        _check_genome(best, "best", genes, scored=True)
    members: dict[int, int] = {}
    for i, saved in enumerate(check_list(state["species"], "species")):
        path = f"species[{i}]"
        check_mapping(saved, path, SPECIES_KEYS)
        key = check_count(saved["key"], f"{path}.key", 1, MAX_COUNTER)
        if key in members.values():
            raise field_error(f"{path}.key", f"repeats species {key}")
        for name in ("created", "last_improved"):
            check_count(saved[name], f"{path}.{name}", 0, generation)
        _check_genome(saved["representative"], f"{path}.representative", genes)
        for j, member in enumerate(check_list(saved["members"], f"{path}.members")):
            if type(member) is not int or member not in keys:
                raise field_error(f"{path}.members[{j}]", "must be the key of one of the genomes")
            if member in members:
                raise field_error(f"{path}.members[{j}]", f"genome {member} is in two species")
            members[member] = key
        for name in ("fitness", "adjusted_fitness"):
            if saved[name] is not None:
                check_real(saved[name], f"{path}.{name}")
        for j, value in enumerate(check_list(saved["fitness_history"], f"{path}.fitness_history")):
            check_real(value, f"{path}.fitness_history[{j}]")
    if len(members) != len(keys):
        loose = min(keys - set(members))
        raise field_error("species", f"leave genome {loose} in no species")
    pairs = check_list(state["genome_to_species"], "genome_to_species")
    mapping = {}
    for i, pair in enumerate(pairs):
        genome, species = check_list(pair, f"genome_to_species[{i}]", 2)
        if type(genome) is not int or genome in mapping or members.get(genome) != species:
            raise field_error(f"genome_to_species[{i}]", "must say each genome's species once")
        mapping[genome] = species
    if len(mapping) != len(members):
        raise field_error("genome_to_species", "must say each genome's species once")
    check_count(state["next_species"], "next_species", 1, MAX_COUNTER)
    check_count(state["next_genome"], "next_genome", 1, MAX_COUNTER)
    if state["next_node"] is not None:
        check_count(state["next_node"], "next_node", len(genes.outputs), MAX_COUNTER)
    ancestry: set[int] = set()
    for i, pair in enumerate(check_list(state["ancestors"], "ancestors")):
        genome, parents = check_list(pair, f"ancestors[{i}]", 2)
        if type(genome) is not int or genome < 0 or genome in ancestry:
            raise field_error(f"ancestors[{i}][0]", "must be a genome key, once")
        ancestry.add(genome)
        parents = check_list(parents, f"ancestors[{i}][1]")
        if len(parents) not in (0, 2):
            raise field_error(f"ancestors[{i}][1]", "must list no parent or two")
        for j, parent in enumerate(parents):
            check_count(parent, f"ancestors[{i}][1][{j}]", 0, MAX_COUNTER)
    saved = check_mapping(state["innovations"], "innovations", ("counter", "generation"))
    counter = check_count(saved["counter"], "innovations.counter", 0, MAX_COUNTER)
    made: set[tuple[int, int, str]] = set()
    for i, row in enumerate(check_list(saved["generation"], "innovations.generation")):
        path = f"innovations.generation[{i}]"
        source, target, mutation, number = check_list(row, path, 4)
        if type(source) is not int or type(target) is not int or mutation not in MUTATIONS:
            raise field_error(path, f"must be [node, node, one of {', '.join(MUTATIONS)}, number]")
        if (source, target, mutation) in made:
            raise field_error(path, "repeats an innovation of the generation")
        made.add((source, target, mutation))
        check_count(number, f"{path}[3]", 1, counter)
    check_python_random(state["random"], "random")
