"""The settings of a training run, validated when built and saved with the run.

``TrainConfig()`` is gacar's default run, a driver for roads it has never seen: the
paper's GA, 75 cars sensing nine rays (:data:`gacar.sensors.DEFAULT_RAYS`, a 10-5-2
network: :data:`gacar.networks.RUN_LAYERS`) for 400 generations of a fixed 30 s lifetime,
each generation on a new default terrain ("racing" mode: checkpoints - 10 * crash +
5000 / time to the end of the road), and the network to export picked on held-out
validation terrains. ``TrainConfig.paper(mode)`` is the paper's own experiment: cars
sensing the paper's five rays (a 6-5-2 network), 330 generations on the single default
terrain with the paper's lifetime (15 s, +5 s after 15 stale generations), the fittest
car exported.
RESULTS.md has the measurements behind these defaults.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

from gacar._core import SensorConfig, genome_size
from gacar.checks import is_real, is_whole
from gacar.fitness import PANEL_FITNESS, RULE_TERMS, Fitness
from gacar.ga import GAConfig
from gacar.imitation import RULE_TEACHERS, check_teacher, paper_ray_columns, teacher_of
from gacar.lifetime import LifetimeSchedule
from gacar.networks import DEFAULT_LAYERS, RUN_LAYERS
from gacar.roads import (
    MAX_VALIDATION_TERRAINS,
    check_seed,
    read_seed,
    seed64,
    seeded_terrain,
    stored_seed,
    training_seeds,
)
from gacar.rules import RULE_LAYERS, RoadRules, RuleSettings, rule_sensors
from gacar.runs.codec import MAX_TEXT
from gacar.sensors import DEFAULT_RAYS, PAPER_RAYS, RaySettings
from gacar.strategies import STRATEGIES, MissingLibrary, neat_default_text, strategy_class
from gacar.terrain import (
    DEFAULT_CANDIDATES,
    DEFAULT_ROADS,
    DEFAULT_STRAIGHT_RATIO,
    Terrain,
    check_generation_args,
)
from gacar.validation import DRIVING_SCORE_BAR

#: Most genes a population may hold (400 MB of float32).
MAX_GENES = 100_000_000

#: Training modes: the fitness preset each uses, and whether the mid-track checkpoint is
#: the finish line that removes a car (mode 2).
MODES: dict[str, tuple[str, bool]] = {
    "racing": ("checkpoints-crash+time", False),
    "consistency": ("checkpoints-crash", False),
    "efficiency": ("checkpoints-crash+time", True),
}

#: Most training terrains a generation may be driven on.
MAX_TERRAINS = 1000
#: Defaults of the generalising run (measured in RESULTS.md): one new terrain every
#: generation was as reliable as a fixed panel of 4, 8 or 16 at a fraction of the time.
DEFAULT_TERRAINS = 1
DEFAULT_NEW_TERRAINS_EVERY = 1
#: Issue 20 (RESULTS.md "Closing the gap"): 400 generations of a fixed 30 s lifetime drive
#: unseen roads closer to their reference drive than 80 generations of the paper's
#: lifetime growing from 15 s did, within the default run's 120 s.
DEFAULT_GENERATIONS = 400
#: Issue 20 (RESULTS.md "Confirming the exported network"): the fastest validated car of
#: a run sometimes crashes on a few unseen roads; 100 more held-out roads catch it.
DEFAULT_CONFIRMATION_TERRAINS = 100


@dataclass(frozen=True)
class TerrainSettings:
    """Arguments of :func:`gacar.terrain.generate_terrain` for the training roads:
    ``seed`` is the first training terrain's seed (see :mod:`gacar.roads`), the others
    apply to every training and validation terrain; ``rules`` puts road rules on them,
    drawn from each terrain's seed (:class:`gacar.rules.RuleSettings`; None: none), or,
    for a run on one road of your own (a road file's, ``gacar train --road FILE``), that
    road's own rules (:class:`gacar.rules.RoadRules`)."""

    seed: int = 0
    roads: int = DEFAULT_ROADS
    straight_ratio: float = DEFAULT_STRAIGHT_RATIO
    candidates: int = DEFAULT_CANDIDATES
    rules: RuleSettings | RoadRules | None = None

    def __post_init__(self) -> None:
        # Checked here, not when the first terrain is generated, so that a bad value is
        # named as the terrain's ("terrain seed", not the GA's "seed") before a run starts.
        check_seed("terrain seed", self.seed)
        _whole("terrain roads", self.roads, low=1)
        if not (is_real(self.straight_ratio) and 0.0 <= self.straight_ratio <= 1.0):
            raise ValueError(
                f"terrain straight_ratio must be a number from 0 to 1, got {self.straight_ratio!r}"
            )
        _whole("terrain candidates", self.candidates, low=1)
        if isinstance(self.rules, dict):  # as a run header holds them
            kind = RoadRules if "tiles" in self.rules else RuleSettings
            object.__setattr__(self, "rules", kind.from_dict(self.rules))
        if not (self.rules is None or isinstance(self.rules, RuleSettings | RoadRules)):
            raise ValueError(
                f"terrain rules must be RuleSettings, RoadRules or None, got {self.rules!r}"
            )

    def terrain_of(self, seed: int) -> Terrain:
        """The terrain of ``seed`` generated with these settings' tile count, straight
        ratio and candidates (:func:`gacar.roads.seeded_terrain`; without rules, which
        :func:`gacar.rules.road_track` puts on its track): a training or validation
        terrain of a run with these settings."""
        return seeded_terrain(seed, self.roads, self.straight_ratio, self.candidates)

    def check_generation(self) -> None:
        """ValueError when :func:`gacar.terrain.generate_terrain` would refuse these
        settings (past its most tiles, or tiles times candidates), before any terrain
        is generated from them (a run file's header is checked so)."""
        check_generation_args(seed64(self.seed), self.roads, self.straight_ratio, self.candidates)


@dataclass(frozen=True)
class LifetimeSettings:
    """The lifetime schedule: ``initial`` seconds, ``+step`` after ``patience``
    generations without a rise of the max fitness (the paper's GI), never past
    ``maximum`` (None: no cap)."""

    initial: float = 15.0
    step: float = 5.0
    patience: int = 15
    maximum: float | None = None

    def __post_init__(self) -> None:
        try:
            self.schedule()
        except ValueError as exc:
            # The schedule names its own fields ("initial"); say they are the lifetime's.
            raise ValueError(f"lifetime {exc}") from None

    def schedule(self) -> LifetimeSchedule:
        """A fresh schedule with these settings."""
        return LifetimeSchedule(self.initial, self.step, self.patience, self.maximum)


#: The default run's lifetime: 30 s for every generation (``LifetimeSettings()`` is the
#: paper's, 15 s growing by 5 s, which ``TrainConfig.paper`` keeps).
DEFAULT_LIFETIME = LifetimeSettings(initial=30.0, step=0.0)


@dataclass(frozen=True)
class TrainConfig:
    """A whole training run. ``seed`` fixes the GA's random numbers (and with the
    terrain seed, the whole run, bit for bit); ``fitness`` is a preset name or
    coefficients like ``"checkpoint_score=1,crash=-10"`` (None: the mode's preset);
    ``threads`` only changes the speed, never the result; ``record_outputs`` keeps every
    output of every car at every step in the run file (the paper's replay data).

    Roads (see :mod:`gacar.roads` for the seeds): each generation drives every car on
    ``terrains`` training terrains in one core call, and a car's fitness is the
    ``panel_fitness`` (``"mean"`` or ``"min"``) of its fitness on each;
    ``new_terrains_every`` renews the panel every that many generations (0: one panel for
    the whole run). After each generation the ``validation_candidates`` fittest cars
    drive ``validation_terrains`` held-out terrains to the end of the road (at most
    :func:`gacar.test_system.time_limit` s each), and the network exported as the run's best
    is the best of them on validation: most roads completed, then the most progress,
    then the shortest mean finishing time (0 validation terrains: the fittest car of the
    run, the earliest of ties, as in the paper). A validated car that completed every
    validation terrain and would become the run's best first drives
    ``confirmation_terrains`` more held-out terrains, and becomes the best only if it
    completes them all (:mod:`gacar.validation`; 0: no confirmation; without validation
    terrains there is nothing to confirm). On roads with rules the validation's first
    place is the mean driving score up to ``driving_score_bar``: cars at the bar or above
    it rank by the rest, the shortest time last (1, a new run's default: the highest
    driving score first; ``gacar train --rules``:
    :data:`gacar.validation.DRIVING_SCORE_BAR`).

    ``strategy`` is the search (:data:`~gacar.strategies.STRATEGIES`): ``"ga"`` the
    paper's GA with ``ga``, ``"cmaes"`` CMA-ES over the same network's weights from step
    size ``cmaes_sigma`` (``ga.population`` candidates), ``"neat"`` NEAT growing graph
    networks under
    ``neat_config``, the text of a neat-python INI file (None: the shipped
    :data:`gacar.strategies.NEAT_DEFAULT_CONFIG`, with 13 inputs on roads with rules,
    whose text is then put in its place, so that the run header holds the config the run
    used), whose ``pop_size`` must be ``ga.population``; NEAT grows its own networks, so its
    ``layers`` stay the fixed network's: the sensors' inputs, 5, 2 (on roads with rules
    those of :data:`gacar.rules.RULE_LAYERS`, the sensors' inputs, 8, 2).

    ``rays`` are what the cars sense the road with (:class:`gacar.sensors.RaySettings`;
    default :data:`gacar.sensors.DEFAULT_RAYS`, nine of 40 m), and ``layers`` must start
    with their inputs (:func:`layers_sensing`); the paper's runs and the runs on roads
    with rules sense the paper's five (:data:`gacar.sensors.PAPER_RAYS`, 6-5-2 networks).

    ``imitate`` names a teacher (:data:`gacar.imitation.TEACHERS`: ``"hand_written"``,
    ``"rule_following"``, ``"tuned_rule_following"``; None: none) that the network is
    first fitted to by behaviour cloning on the run's training roads; generation 0 is then
    that network and mutants of it (CMA-ES: its mean), not random genomes
    (:mod:`gacar.imitation`)."""

    mode: str = "racing"
    generations: int = DEFAULT_GENERATIONS
    seed: int = 0
    fitness: str | None = None
    layers: tuple[int, ...] = RUN_LAYERS
    threads: int | None = None
    record_outputs: bool = False
    terrain: TerrainSettings = field(default_factory=TerrainSettings)
    terrains: int = DEFAULT_TERRAINS
    new_terrains_every: int = DEFAULT_NEW_TERRAINS_EVERY
    panel_fitness: str = "mean"
    validation_terrains: int = 10
    validation_candidates: int = 3
    confirmation_terrains: int = DEFAULT_CONFIRMATION_TERRAINS
    driving_score_bar: float = 1.0
    ga: GAConfig = field(default_factory=GAConfig)
    lifetime: LifetimeSettings = field(default_factory=lambda: DEFAULT_LIFETIME)
    strategy: str = "ga"
    cmaes_sigma: float = 0.5
    neat_config: str | None = None
    imitate: str | None = None
    rays: RaySettings = DEFAULT_RAYS

    def __post_init__(self) -> None:
        for name in ("fitness", "neat_config"):  # before either is parsed
            check_text(name, getattr(self, name))
        if not isinstance(self.rays, RaySettings):  # before the sensors are built of them
            raise ValueError(
                f"rays must be gacar.sensors.RaySettings, got {type(self.rays).__name__}"
            )
        if self.strategy not in STRATEGIES:
            raise ValueError(
                f"strategy must be one of {', '.join(STRATEGIES)}, got {self.strategy!r}"
            )
        self._check_neat()
        self._check_imitation()
        if not is_real(self.cmaes_sigma) or not 0 < self.cmaes_sigma < math.inf:
            raise ValueError(f"cmaes_sigma must be a positive number, got {self.cmaes_sigma!r}")
        if self.strategy != "cmaes" and self.cmaes_sigma != _LATER_DEFAULTS["cmaes_sigma"]:
            raise ValueError(f"cmaes_sigma is for strategy 'cmaes', not {self.strategy!r}")
        if self.strategy == "cmaes" and self.ga.population < 2:
            raise ValueError(f"CMA-ES needs a population of at least 2, got {self.ga.population}")
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        _whole("generations", self.generations, low=1)
        check_seed("seed", self.seed)
        _whole("terrains", self.terrains, low=1, high=MAX_TERRAINS)
        _whole("new_terrains_every", self.new_terrains_every, low=0)
        if self.panel_fitness not in PANEL_FITNESS:
            raise ValueError(
                f"panel_fitness must be one of {', '.join(PANEL_FITNESS)}, "
                f"got {self.panel_fitness!r}"
            )
        _whole("validation_terrains", self.validation_terrains, low=0, high=MAX_VALIDATION_TERRAINS)
        _whole("validation_candidates", self.validation_candidates, low=1)
        _whole(
            "confirmation_terrains",
            self.confirmation_terrains,
            low=0,
            high=MAX_VALIDATION_TERRAINS - self.validation_terrains,
        )
        bar = self.driving_score_bar
        if not (is_real(bar) and 0.0 <= bar <= 1.0):
            raise ValueError(
                f"driving_score_bar (--driving-score-bar) must be a number in [0, 1], got {bar!r}"
            )
        if bar != 1.0 and self.terrain.rules is None:
            raise ValueError(
                "driving_score_bar (--driving-score-bar) is for runs on roads with rules "
                f"(--rules), got {bar!r} without rules"
            )
        if self.validation_terrains > 0 and self.validation_candidates > self.ga.population:
            # Only a run that validates drives the candidates: a population smaller than
            # the default 3 must not fail on a setting that run never uses.
            raise ValueError(
                f"validation_candidates must be at most the population "
                f"({self.ga.population}), got {self.validation_candidates}"
            )
        if self.threads is not None:
            _whole("threads", self.threads, low=1)
        if not isinstance(self.record_outputs, bool):
            raise ValueError(f"record_outputs must be True or False, got {self.record_outputs!r}")
        if not all(is_whole(n) for n in self.layers):
            raise ValueError(f"layers must be whole numbers, got {self.layers!r}")
        genes = self.ga.population * genome_size(self.layers)  # checks their count and sizes
        inputs = self.sensors.inputs
        if self.layers[0] != inputs:
            raise ValueError(
                f"layers must start with the {inputs} inputs of {self.sensors_named}, "
                f"got {tuple(self.layers)}"
            )
        if genes > MAX_GENES:
            raise ValueError(
                f"population x genome size must be at most {MAX_GENES:,} genes, got {genes:,}"
            )
        if isinstance(self.terrain.rules, RoadRules) and (
            self.terrains != 1 or self.new_terrains_every != 0 or self.validation_terrains != 0
        ):
            raise ValueError(
                "terrain rules of one road (RoadRules, a road file's) are for a run on that "
                "road alone: terrains=1, new_terrains_every=0, validation_terrains=0"
            )
        rule_terms = set(self.fitness_function().coefficients) & set(RULE_TERMS)
        if rule_terms and self.terrain.rules is None:
            raise ValueError(
                f"fitness terms {', '.join(sorted(rule_terms))} are measured on roads with "
                "rules: give terrain rules (gacar train --rules)"
            )
        last = self.generations - 1  # every training seed of the run must be a 64-bit one
        training_seeds(self.terrain.seed, self.terrains, self.new_terrains_every, last)

    def _check_neat(self) -> None:
        """A NEAT run's config text must be one neat-python and the cars can use, with
        its ``pop_size`` the run's population; other runs hold none. Without neat-python
        installed only its type is checked: a NEAT run's file still loads, tests and
        replays (the core drives its graphs), and training it says what to install."""
        if self.strategy != "neat":
            if self.neat_config is not None:
                raise ValueError(f"neat_config is for strategy 'neat', not {self.strategy!r}")
            return
        inputs = self.sensors.inputs
        if self.neat_config is None:
            object.__setattr__(self, "neat_config", neat_default_text(inputs))
        if not isinstance(self.neat_config, str):
            raise ValueError(
                f"neat_config must be the text of a NEAT config file, got {self.neat_config!r}"
            )
        base = DEFAULT_LAYERS if self.terrain.rules is None else RULE_LAYERS
        fixed = layers_sensing(base, self.rays, self.terrain.rules)
        if tuple(self.layers) != fixed:
            raise ValueError(
                f"layers {tuple(self.layers)} are the fixed network's: NEAT grows its own "
                f"(leave them {fixed})"
            )
        try:
            neat = strategy_class("neat")
        except MissingLibrary:
            return
        genomes = neat.config_of(self.neat_config)
        if genomes.genome_config.num_inputs != inputs:
            raise ValueError(
                f"the NEAT config's num_inputs ({genomes.genome_config.num_inputs}) must be the "
                f"{inputs} inputs of {self.sensors_named}"
            )
        size = genomes.pop_size
        if self.ga.population != size:
            raise ValueError(
                f"population ({self.ga.population}) must be the NEAT config's pop_size "
                f"({size}): give --population {size} (Python: ga=GAConfig(population={size}))"
            )

    def _check_imitation(self) -> None:
        """A run that starts from a teacher (:mod:`gacar.imitation`) trains fixed networks
        the teacher can drive through: not NEAT's, and the rule-following teacher only on
        roads with rules (it reads their channels)."""
        if check_teacher(self.imitate) is None:
            return
        if self.strategy == "neat":
            raise ValueError(
                "imitate (--imitate) starts the fixed network from a teacher; strategy 'neat' "
                "grows its own networks: use ga or cmaes"
            )
        if self.imitate in RULE_TEACHERS and self.terrain.rules is None:
            raise ValueError(
                f"imitate (--imitate) {self.imitate!r} reads the rule channels: give terrain "
                "rules (gacar train --rules) or imitate 'hand_written'"
            )
        teacher_of(self.imitate, self.rays)  # the teacher reads the paper's five rays

    @classmethod
    def paper(cls, mode: str = "consistency", **changes: Any) -> TrainConfig:
        """The paper's experiment in ``mode`` (``"consistency"`` or ``"efficiency"``):
        cars sensing the paper's five rays (:data:`~gacar.sensors.PAPER_RAYS`, 6-5-2
        networks: :data:`~gacar.networks.DEFAULT_LAYERS`), 330 generations on the single
        default terrain with the paper's lifetime (``LifetimeSettings()``: 15 s, +5 s after
        15 generations without a rise), the run's best network the fittest car (no
        validation); ``changes`` replace any other field (other ``rays`` without
        ``layers`` start the layers with their inputs)."""
        settings: dict[str, Any] = {
            "mode": mode,
            "generations": 330,
            "lifetime": LifetimeSettings(),
            "terrains": 1,
            "new_terrains_every": 0,
            "validation_terrains": 0,
            "confirmation_terrains": 0,
            "rays": PAPER_RAYS,
        }
        rays = changes.get("rays", PAPER_RAYS)
        rules = getattr(changes.get("terrain"), "rules", None)
        if isinstance(rays, RaySettings) and isinstance(rules, RuleSettings | RoadRules | None):
            settings["layers"] = layers_sensing(DEFAULT_LAYERS, rays, rules)
        return cls(**{**settings, **changes})

    @classmethod
    def with_rules(cls, **changes: Any) -> TrainConfig:
        """gacar's default run on roads with rules (:data:`RULES_RUN`): training and
        validation terrains with :class:`~gacar.rules.RuleSettings`' rules, cars sensing
        them (:data:`~gacar.rules.RULE_LAYERS` networks), the ``rules+time`` fitness preset
        (the racing fitness less the infractions' penalties, its time bonus 35000 / time:
        :data:`gacar.fitness.RULES_TIME_BONUS`), a lifetime of 240 s from the
        first generation (a road with rules takes about 100 s to drive), a first
        generation fitted to the tuned rule driver (``imitate``,
        :func:`gacar.test_system.tuned_rule_driver`, :mod:`gacar.imitation`; not for
        ``strategy="neat"``), then 20 generations on 2 new training roads each, mutations
        of at most 0.2 (``GAConfig(mutation_scale=0.2)``: the fitted network is tuned, not
        replaced) and 100 validation roads (the export: the fastest car at a driving score
        of :data:`gacar.validation.DRIVING_SCORE_BAR` there, :meth:`ValidationScore.key
        <gacar.validation.ValidationScore.key>`), the cars sensing the paper's five
        rays (:data:`~gacar.sensors.PAPER_RAYS`); ``changes`` replace any field (a
        ``terrain`` without rules is given them; other ``rays`` start the layers with
        their inputs, and without the paper's five, which the teacher reads, leave
        ``imitate`` None)."""
        terrain = changes.pop("terrain", TerrainSettings())
        if terrain.rules is None:
            terrain = replace(terrain, rules=RuleSettings())
        defaults = dict(RULES_RUN)
        rays = changes.get("rays", PAPER_RAYS)
        if isinstance(rays, RaySettings) and not rays.is_paper:
            defaults["layers"] = layers_sensing(RULE_LAYERS, rays, terrain.rules)
            if paper_ray_columns(rays) is None:
                defaults["imitate"] = None
        if changes.get("strategy") == "neat":
            defaults["imitate"] = None  # NEAT grows its own networks from nothing
        return cls(**{**defaults, **changes, "terrain": terrain})

    def fitness_function(self) -> Fitness:
        """The fitness this run scores cars with."""
        if self.fitness is None:
            return Fitness.parse(MODES[self.mode][0])
        if not isinstance(self.fitness, str):
            raise ValueError(
                f"fitness must be a preset name or coefficients as text, got {self.fitness!r}"
            )
        return Fitness.parse(self.fitness)

    @property
    def sensors(self) -> SensorConfig:
        """The cars' sensors: the run's ``rays`` and the speed, and on roads with rules
        the rule channels (:func:`gacar.rules.rule_sensors`)."""
        return rule_sensors(self.terrain.rules, self.rays)

    @property
    def sensors_named(self) -> str:
        """The run's sensors in words, for the messages that refuse a network or a NEAT
        config of other inputs: ``"the sensors of roads without rules"``, the rays'
        count and angles added when they are not the paper's five."""
        ruled = "with" if self.terrain.rules else "without"
        if self.rays.is_paper:
            return f"the sensors of roads {ruled} rules"
        return (
            f"the sensors of roads {ruled} rules with {self.rays.count} rays "
            f"(--rays={self.rays.angles_text}, --ray-range {self.rays.range:g})"
        )

    @property
    def mid_finish(self) -> bool:
        """Whether the mid-track checkpoint ends a car's run (mode 2)."""
        return MODES[self.mode][1]

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON / MessagePack types; a seed of 2⁶⁴ or more is its decimal digits."""
        data = asdict(self)
        data["layers"] = list(self.layers)
        data["seed"] = stored_seed(self.seed)
        data["terrain"]["seed"] = stored_seed(self.terrain.seed)
        if self.terrain.rules is None:
            # Roads with rules came after run files existed: a run without them keeps
            # the header it always had.
            del data["terrain"]["rules"]
        else:
            data["terrain"]["rules"] = self.terrain.rules.to_dict()
        data["rays"] = self.rays.to_dict()
        for name, default in _LATER_DEFAULTS.items():
            # Settings added after run files existed are written only when changed, so a
            # run with their defaults keeps the header it always had.
            if data[name] == default:
                del data[name]
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        """The config :meth:`to_dict` wrote; unknown or missing keys are errors."""
        if not isinstance(data, dict):
            raise ValueError(f"a train config must be a mapping, got {type(data).__name__}")
        parts = {"terrain": TerrainSettings, "ga": GAConfig, "lifetime": LifetimeSettings}
        values: dict[str, Any] = {}
        for f in fields(cls):
            if f.name not in data and f.name in _LATER_DEFAULTS:
                # A header without a later setting was written with (or before) its
                # first value, which may not be a new run's: rays left out are the
                # paper's five, confirmation terrains left out none.
                data = {**data, f.name: _LATER_DEFAULTS[f.name]}
            if f.name not in data:
                raise ValueError(f"train config lacks {f.name!r}")
            value = data[f.name]
            if f.name == "seed":
                value = read_seed("seed", value)
            elif f.name == "terrain" and isinstance(value, dict) and "seed" in value:
                value = {**value, "seed": read_seed("terrain seed", value["seed"])}
            if f.name in parts:
                value = _part(parts[f.name], f.name, value)
            elif f.name == "rays":
                value = RaySettings.from_dict(value)
            elif f.name == "layers":
                value = tuple(value)
            values[f.name] = value
        unknown = set(data) - set(values)
        if unknown:
            raise ValueError(f"train config has unknown keys: {', '.join(sorted(unknown))}")
        return cls(**values)


#: What gacar's default run on roads with rules changes from :class:`TrainConfig`'s
#: defaults besides the terrain's rules (measured in RESULTS.md, "Roads with rules").
RULES_RUN: dict[str, Any] = {
    "fitness": "rules+time",
    "layers": RULE_LAYERS,
    "generations": 20,
    "terrains": 2,
    "validation_terrains": 100,
    "ga": GAConfig(mutation_scale=0.2),
    "lifetime": LifetimeSettings(initial=240.0, step=0.0),
    "imitate": "tuned_rule_following",
    "driving_score_bar": DRIVING_SCORE_BAR,
    "rays": PAPER_RAYS,
    "confirmation_terrains": 0,
}

#: Fields a run header holds only when they differ from these values, what a header
#: without them means: the settings' defaults, but for the rays, the paper's five, and
#: no confirmation terrains (every run before those settings existed), where a new run
#: senses nine rays and confirms on 100 terrains.
_LATER_DEFAULTS: dict[str, Any] = {
    "strategy": "ga",
    "cmaes_sigma": 0.5,
    "neat_config": None,
    "imitate": None,
    "rays": PAPER_RAYS.to_dict(),
    "confirmation_terrains": 0,
    "driving_score_bar": 1.0,
}


def layers_sensing(
    layers: tuple[int, ...], rays: RaySettings, rules: RuleSettings | RoadRules | None
) -> tuple[int, ...]:
    """``layers`` with the first one the inputs of cars sensing ``rays`` (and the rule
    channels on roads with ``rules``): the network of a run of those rays."""
    return (rule_sensors(rules, rays).inputs, *layers[1:])


def _part(kind: type, name: str, value: Any) -> Any:
    if not isinstance(value, dict):
        raise ValueError(f"train config {name} must be a mapping, got {value!r}")
    try:
        return kind(**value)
    except TypeError as exc:
        raise ValueError(f"train config {name}: {exc}") from None


def check_text(name: str, text: object) -> None:
    """Refuses a text setting longer than a run file holds in one string (its header
    keeps the config): :data:`gacar.runs.codec.MAX_TEXT` bytes of UTF-8."""
    if isinstance(text, str) and len(text) > MAX_TEXT // 4:  # 4 bytes a character at most
        size = len(text.encode("utf-8", "surrogatepass"))
        if size > MAX_TEXT:
            raise ValueError(
                f"{name} must be at most {MAX_TEXT:,} bytes, the longest text a run file "
                f"holds, got {size:,}"
            )


def _whole(name: str, value: object, *, low: int, high: int | None = None) -> None:
    if not is_whole(value) or value < low or (high is not None and value > high):
        bounds = f">= {low}" if high is None else f"from {low} to {high}"
        raise ValueError(f"{name} must be a whole number {bounds}, got {value!r}")
