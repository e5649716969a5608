"""neat-python's INI config, read and checked for the cars: one line naming the key for
anything neat-python (or the core) cannot use.

neat-python itself refuses unknown keys in every section but ``[DefaultGenome]``, reports
some bad values with bare exceptions (an ``AssertionError`` for an unknown
``initial_connection``) or not until the run (``species_fitness_func``), and accepts
impossible numbers (a ``weight_max_value`` below ``weight_min_value``, a probability of
2, a NaN ``weight_max_value`` that turns clamping off, a negative ``weight_init_stdev``,
a ``bias_max_value`` of 1e300 that overflows neat-python's statistics mid-run).
:func:`load_config` checks those first, then sizes within the caps below (so that no
config makes neat-python take gigabytes or minutes), then what the cars need: the inputs
of some car's sensors (6 with the paper's five rays, 10 with a new run's nine, 13 on
roads with rules; a run checks its
own count), 2 outputs, feed-forward networks of the activations and aggregation
the core computes, and
the trainer (not a fitness threshold) deciding when a run stops.
"""

from __future__ import annotations

import math
import re
import tempfile
from configparser import ConfigParser, InterpolationError, MissingSectionHeaderError
from configparser import Error as ConfigParserError
from pathlib import Path

import neat
from neat.genome import DefaultGenomeConfig
from neat.math_util import stat_functions

from gacar import _core
from gacar.errors import NeatConfigError
from gacar.networks import COMMAND_OUTPUTS, DRIVER_INPUTS
from gacar.runs.codec import MAX_TEXT
from gacar.sensors import MAX_RAYS, PAPER_ANGLES

#: The aggregations the core computes (its activations: :data:`gacar._core.ACTIVATIONS`).
AGGREGATIONS = ("sum",)
GENOME = "DefaultGenome"

#: Most genomes a generation (``pop_size``): 133 times the shipped config's 75.
#: neat-python keeps every gene as a Python object (a ``pop_size`` of 200,000 took
#: 1.3 GB before the first generation).
MAX_POP_SIZE = 10_000
#: Most hidden nodes a genome starts with (``num_hidden``; the shipped config's 0).
#: ``num_hidden = 100000`` took 2 GB and 40 s before the first generation.
MAX_HIDDEN = 1_000
#: Most genes (nodes and connections, all genomes together) the first generation may
#: start with, counted as if fully connected: the shipped config's is 1,050 (75 genomes
#: of 2 nodes and 12 links); neat-python makes about 50,000 a second.
MAX_INITIAL_GENES = 200_000
#: Largest magnitude of a gene's number settings (``*_min_value``, ``*_max_value``,
#: ``*_init_mean``, ``*_init_stdev``, ``*_mutate_power``; the shipped config's are at
#: most 30): genes are float32 values of the core, and neat-python squares their
#: differences (a ``bias_max_value`` of 1e300 overflows them).
MAX_GENE_VALUE = 1e6
#: Fewest and most inputs a car's sensors give: one ray and the speed; :data:`MAX_RAYS`,
#: the speed and the rule channels (the paper's five rays give :data:`DRIVER_INPUTS`).
SENSED_INPUTS = (
    DRIVER_INPUTS[0] - len(PAPER_ANGLES) + 1,
    DRIVER_INPUTS[1] - len(PAPER_ANGLES) + MAX_RAYS,
)
#: The ``*_init_type`` values neat-python knows (it tests for these words).
INIT_TYPES = ("gaussian", "normal", "uniform")


def load_config(text: str, where: str = "NEAT config") -> neat.Config:
    """neat-python's config from INI ``text``; errors become one :class:`NeatConfigError`
    line naming the key (``where`` says which file). A text past
    :data:`gacar.runs.codec.MAX_TEXT` bytes is refused before it is parsed (a run header
    holds it)."""
    if not isinstance(text, str):
        raise NeatConfigError(f"{where}: a NEAT config is text, got {type(text).__name__}")
    size = len(text.encode("utf-8", "surrogatepass")) if len(text) > MAX_TEXT // 4 else 0
    if size > MAX_TEXT:
        raise NeatConfigError(
            f"{where}: a NEAT config of {size:,} bytes, more than the {MAX_TEXT:,} a run file "
            "holds in one text"
        )
    parser = ConfigParser()
    try:
        parser.read_string(text)
    except MissingSectionHeaderError:
        hint = " (this takes the config's text, not a path)" if "\n" not in text.strip() else ""
        raise NeatConfigError(
            f"{where}: not an INI file, no [section] at its start{hint}"
        ) from None
    except ConfigParserError as exc:
        raise NeatConfigError(f"{where}: {' '.join(str(exc).split())}") from None
    _check_interpolations(parser, where)
    _check_choices(parser, where)
    _check_sizes(parser, where)
    config = _neat_config(text, parser, where)
    _check_keys(parser, config, where)
    _check_numbers(config, where)
    _check_gene_numbers(config, where)
    _check_for_the_cars(config, where)
    return config


def _check_interpolations(parser: ConfigParser, where: str) -> None:
    """Every value read as neat-python reads it: a ``%(name)s`` naming no key, or a lone
    ``%``, named with its key."""
    for section in parser.sections():
        for key in parser.options(section):
            try:
                parser.get(section, key)
            except InterpolationError as exc:
                raw = parser.get(section, key, raw=True)
                reference = getattr(exc, "reference", None)
                why = (
                    f"%({reference})s names no key of [{section}]"
                    if reference is not None
                    else str(exc).splitlines()[0]
                )
                raise NeatConfigError(
                    f"{where}: [{section}] {key} = {raw}: {why} (%(key)s stands for another "
                    "key's value; write %% for a percent sign)"
                ) from None


def _whole_value(parser: ConfigParser, section: str, key: str) -> int | None:
    """The whole number at ``key``, or None when it is missing or not one (neat-python
    then names it)."""
    value = _value(parser, section, key)
    try:
        return None if value is None else int(value)
    except ValueError:
        return None


def _check_sizes(parser: ConfigParser, where: str) -> None:
    """``pop_size``, ``num_hidden`` and the first generation's genes within their caps
    (:data:`MAX_POP_SIZE`, :data:`MAX_HIDDEN`, :data:`MAX_INITIAL_GENES`), before
    neat-python makes any genome."""
    population = _whole_value(parser, "NEAT", "pop_size")
    if population is not None and not 1 <= population <= MAX_POP_SIZE:
        raise NeatConfigError(
            f"{where}: [NEAT] pop_size must be from 1 to {MAX_POP_SIZE:,} genomes, got "
            f"{population:,}"
        )
    hidden = _whole_value(parser, GENOME, "num_hidden")
    if hidden is not None and hidden > MAX_HIDDEN:
        raise NeatConfigError(
            f"{where}: [{GENOME}] num_hidden must be at most {MAX_HIDDEN:,} nodes a genome "
            f"starts with, got {hidden:,}"
        )
    inputs = _whole_value(parser, GENOME, "num_inputs")
    outputs = _whole_value(parser, GENOME, "num_outputs")
    if None in (population, hidden, inputs, outputs):
        return
    assert population is not None and hidden is not None  # for the type checker
    assert inputs is not None and outputs is not None
    if min(inputs, outputs, hidden) < 0:
        return  # named by the checks that follow
    links = inputs * hidden + hidden * outputs + inputs * outputs
    genes = population * (hidden + outputs + links)
    if genes > MAX_INITIAL_GENES:
        raise NeatConfigError(
            f"{where}: [NEAT] pop_size {population:,} genomes of {hidden:,} hidden nodes "
            f"([{GENOME}] num_hidden) start with up to {genes:,} genes, more than the "
            f"{MAX_INITIAL_GENES:,} a first generation may hold"
        )


def _neat_config(text: str, parser: ConfigParser, where: str) -> neat.Config:
    """neat-python's own reading of ``text``, its errors named by key."""
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "neat.ini"
        path.write_text(text)
        try:
            return neat.Config(
                neat.DefaultGenome,
                neat.DefaultReproduction,
                neat.DefaultSpeciesSet,
                neat.DefaultStagnation,
                str(path),
            )
        except Exception as exc:  # neat-python raises plain Exceptions of many kinds
            message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            key = _key_of(str(exc), parser)
            named = f"{key}: " if key and key.split()[-1] not in message else ""
            raise NeatConfigError(f"{where}: {named}{message}") from None


def _key_of(message: str, parser: ConfigParser) -> str | None:
    """The ``[section] key`` whose value neat-python's ``message`` complains about."""
    quoted = re.findall(r"'([^']*)'", message)
    for section in parser.sections():
        for key, value in parser.items(section):
            if key in quoted or value.strip() in quoted:
                return f"[{section}] {key}"
    return None


def _value(parser: ConfigParser, section: str, key: str) -> str | None:
    return parser.get(section, key, fallback=None) if parser.has_section(section) else None


def _check_choices(parser: ConfigParser, where: str) -> None:
    """Named choices and ranges neat-python checks late or without saying what it
    accepts."""
    connection = _value(parser, GENOME, "initial_connection")
    if connection is not None:
        kind, *fraction = connection.split() or [""]
        allowed = DefaultGenomeConfig.allowed_connectivity
        if kind.startswith("partial"):
            valid = len(fraction) == 1 and _is_fraction(fraction[0])
        else:
            valid = not fraction
        if kind not in allowed or not valid:
            raise NeatConfigError(
                f"{where}: [{GENOME}] initial_connection: {connection!r} is not one of "
                f"{', '.join(allowed)} (the partial ones with a fraction from 0 to 1, "
                "'partial_direct 0.5')"
            )
    for kind, supported in (("activation", _core.ACTIVATIONS), ("aggregation", AGGREGATIONS)):
        options = (_value(parser, GENOME, f"{kind}_options") or "").split()
        default = _value(parser, GENOME, f"{kind}_default")
        named = dict.fromkeys([*options, *([default] if default else [])])
        unknown = [name for name in named if name not in supported and name != "random"]
        if unknown:
            raise NeatConfigError(
                f"{where}: [{GENOME}] {kind}_options / {kind}_default: "
                f"{', '.join(map(repr, unknown))} not supported by the core (supported: "
                f"{', '.join(supported)})"
            )
        if default and default != "random" and options and default not in options:
            raise NeatConfigError(
                f"{where}: [{GENOME}] {kind}_default {default!r} must be one of its "
                f"{kind}_options ({', '.join(options)})"
            )
    for key in parser.options(GENOME) if parser.has_section(GENOME) else ():
        top = key.replace("_min_value", "_max_value")
        if key.endswith("_min_value") and parser.has_option(GENOME, top):
            try:
                low, high = float(parser.get(GENOME, key)), float(parser.get(GENOME, top))
            except ValueError:
                continue  # neat-python names the value that is not a number
            if high < low:
                raise NeatConfigError(
                    f"{where}: [{GENOME}] {top} ({high:g}) is below {key} ({low:g})"
                )
    fitness = _value(parser, "DefaultStagnation", "species_fitness_func")
    if fitness is not None and fitness not in stat_functions:
        raise NeatConfigError(
            f"{where}: [DefaultStagnation] species_fitness_func: {fitness!r} is not one of "
            f"{', '.join(stat_functions)}"
        )


def _is_fraction(word: str) -> bool:
    try:
        return 0.0 <= float(word) <= 1.0
    except ValueError:
        return False


def _check_keys(parser: ConfigParser, config: neat.Config, where: str) -> None:
    """Keys of ``[DefaultGenome]`` neat-python does not know (it checks every other
    section itself, not this one)."""
    known = {p.name for p in config.genome_config._params}
    unknown = [key for key in parser.options(GENOME) if key not in known]
    if unknown:
        raise NeatConfigError(
            f"{where}: [{GENOME}] unknown key {unknown[0]!r} (a misspelled key would "
            "leave its setting at neat-python's default)"
        )


def _check_numbers(config: neat.Config, where: str) -> None:
    """Numbers neat-python accepts but cannot use: shares outside [0, 1], negative
    counts."""
    genome = config.genome_config
    for name in sorted(vars(genome)):
        value = getattr(genome, name)
        if name.endswith(("_rate", "_prob")) and not 0.0 <= value <= 1.0:
            raise NeatConfigError(
                f"{where}: [{GENOME}] {name} must be a probability from 0 to 1, got {value}"
            )
    if genome.num_hidden < 0:
        raise NeatConfigError(f"{where}: [{GENOME}] num_hidden must be at least 0")
    reproduction = config.reproduction_config
    if not 0.0 < reproduction.survival_threshold <= 1.0:
        raise NeatConfigError(
            f"{where}: [DefaultReproduction] survival_threshold must be above 0 and at "
            f"most 1, got {reproduction.survival_threshold}"
        )
    for section, part, key in (
        ("DefaultReproduction", reproduction, "elitism"),
        ("DefaultReproduction", reproduction, "min_species_size"),
        ("DefaultStagnation", config.stagnation_config, "species_elitism"),
        ("DefaultStagnation", config.stagnation_config, "max_stagnation"),
    ):
        least = 1 if key in ("min_species_size", "max_stagnation") else 0
        if getattr(part, key) < least:
            raise NeatConfigError(f"{where}: [{section}] {key} must be at least {least}")


def _check_gene_numbers(config: neat.Config, where: str) -> None:
    """The number settings of every float attribute of the genes (bias, response,
    weight, ...): finite, within +-:data:`MAX_GENE_VALUE`, spreads and mutation powers not
    negative, a known ``init_type``; the speciation coefficients finite and not negative,
    the threshold positive; the enabled flag's added rates probabilities."""
    genome = config.genome_config
    attributes = [
        *genome.node_gene_type._gene_attributes,
        *genome.connection_gene_type._gene_attributes,
    ]
    for attribute in attributes:
        name = attribute.name
        if not hasattr(attribute, "min_value_name"):  # not a float attribute
            continue
        for item in ("min_value", "max_value", "init_mean", "init_stdev", "mutate_power"):
            key = f"{name}_{item}"
            value = getattr(genome, key)
            low = 0.0 if item in ("init_stdev", "mutate_power") else -MAX_GENE_VALUE
            if not math.isfinite(value) or not low <= value <= MAX_GENE_VALUE:
                raise NeatConfigError(
                    f"{where}: [{GENOME}] {key} must be a number from {low:g} to "
                    f"{MAX_GENE_VALUE:g}, got {value!r}"
                )
        init_type = str(getattr(genome, f"{name}_init_type"))
        if not any(word in init_type.lower() for word in INIT_TYPES):
            raise NeatConfigError(
                f"{where}: [{GENOME}] {name}_init_type: {init_type!r} is not one of "
                f"{', '.join(INIT_TYPES)}"
            )
    for key in ("compatibility_disjoint_coefficient", "compatibility_weight_coefficient"):
        value = getattr(genome, key)
        if not math.isfinite(value) or not 0.0 <= value <= MAX_GENE_VALUE:
            raise NeatConfigError(
                f"{where}: [{GENOME}] {key} must be a number from 0 to {MAX_GENE_VALUE:g}, "
                f"got {value!r}"
            )
    for key in ("enabled_rate_to_true_add", "enabled_rate_to_false_add"):
        value = getattr(genome, key, 0.0)
        if not 0.0 <= value <= 1.0:
            raise NeatConfigError(
                f"{where}: [{GENOME}] {key} must be a probability from 0 to 1, got {value}"
            )
    threshold = config.species_set_config.compatibility_threshold
    if not math.isfinite(threshold) or not threshold > 0:
        raise NeatConfigError(
            f"{where}: [DefaultSpeciesSet] compatibility_threshold must be a positive "
            f"number, got {threshold!r}"
        )


def _check_for_the_cars(config: neat.Config, where: str) -> None:
    """What the cars and the trainer need of a config."""
    genome = config.genome_config
    least, most = SENSED_INPUTS
    if not least <= genome.num_inputs <= most:
        raise NeatConfigError(
            f"{where}: [{GENOME}] num_inputs must be the inputs of the cars' sensors, from "
            f"{least} to {most} ({DRIVER_INPUTS[0]} with the paper's five rays, "
            f"{DRIVER_INPUTS[1]} on roads with rules), got {genome.num_inputs}"
        )
    if genome.num_outputs != COMMAND_OUTPUTS:
        raise NeatConfigError(
            f"{where}: [{GENOME}] num_outputs must be {COMMAND_OUTPUTS} for the cars, "
            f"got {genome.num_outputs}"
        )
    if not config.no_fitness_termination:
        raise NeatConfigError(
            f"{where}: [NEAT] no_fitness_termination must be true: the trainer decides when "
            "to stop, a generation always follows a tell"
        )
    if not genome.feed_forward:
        raise NeatConfigError(f"{where}: [{GENOME}] feed_forward must be true for the core")
