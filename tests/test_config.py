"""Train config errors name what the user gave: the option typed, not a setting it clashed with."""

from __future__ import annotations

import pytest

from gacar.cli import main
from gacar.config import LifetimeSettings, TerrainSettings, TrainConfig
from gacar.ga import GAConfig
from gacar.roads import seed64
from gacar.sensors import RaySettings
from gacar.terrain import MAX_ROADS, MAX_SEARCH_TILES, generate_terrain


def _cli_error(tmp_path, capsys, *args: str) -> str:
    """The one stderr line of a ``gacar train`` that must fail with exit code 2 before it
    trains anything."""
    out = tmp_path / "run"
    argv = ["train", "--quiet", "--generations", "1", "--out", str(out), *args]
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not out.exists()  # refused before the run folder was made
    return err


@pytest.mark.parametrize(
    ("args", "message", "not_named"),
    [
        # The default keeps 2 elites: a population of 1 is the population's fault.
        (["--population", "1"], "population must be at least 2", "elites must"),
        (["--paper", "--population", "1"], "population must be at least 2", "elites must"),
        (["--population", "3", "--validation-candidates", "5"], "at most the population (3)", ""),
        # The terrain's seed, not the GA's --seed.
        (["--terrain-seed", "-1"], "terrain seed must be a whole number", "error: seed"),
        (["--terrain-seed", str(2**5000)], "terrain seed must be a whole number", "Traceback"),
        (["--roads", "0"], "terrain roads must be a whole number >= 1, got 0", ""),
        (["--straight", "2"], "terrain straight_ratio must be a number from 0 to 1", ""),
        (["--candidates", "0"], "terrain candidates must be a whole number >= 1", ""),
        (["--lifetime", "0"], "lifetime initial must be greater than 0", ""),
        (["--lifetime", "nan"], "lifetime initial must be a finite number", ""),
        (["--lifetime-step", "-1"], "lifetime step must be at least 0", ""),
        (["--terrains", "0"], "terrains must be", ""),
        (["--new-terrains-every", "-2"], "new_terrains_every must be", ""),
        (["--validation-terrains", "5000"], "validation_terrains must be", ""),
        (["--panel-fitness", "median"], "invalid choice: 'median'", ""),
    ],
)
def test_bad_train_options_name_the_option_given(tmp_path, capsys, args, message, not_named):
    err = _cli_error(tmp_path, capsys, *args)
    assert err.startswith("gacar train: error: ") and message in err
    assert not not_named or not_named not in err


def test_a_small_population_needs_no_other_setting():
    """The default validation candidates (3) are only checked against the population when
    the run validates; the paper's run (no validation) takes a population of 2."""
    assert TrainConfig.paper(ga=GAConfig(population=2)).ga.population == 2
    with pytest.raises(ValueError, match=r"validation_candidates must be at most the population"):
        TrainConfig(ga=GAConfig(population=2))


def test_elites_are_named_when_they_are_not_the_default():
    with pytest.raises(ValueError, match=r"elites must be in \[0, 3\], got 4"):
        GAConfig(population=3, elites=4)
    with pytest.raises(ValueError, match="population must be at least 2"):
        GAConfig(population=1)
    assert GAConfig(population=1, elites=0).population == 1


def test_terrain_settings_name_the_terrain():
    assert TerrainSettings(seed=2**64).seed == 2**64
    with pytest.raises(ValueError, match="terrain seed"):
        TerrainSettings(seed=-1)
    with pytest.raises(ValueError, match="terrain roads"):
        TerrainSettings(roads=True)


def test_terrain_settings_generate_their_terrains():
    settings = TerrainSettings(seed=4, roads=6, straight_ratio=0.5, candidates=50)
    terrain = settings.terrain_of(9)
    assert terrain == generate_terrain(9, 6, 0.5, 50)  # the seed given, not the settings'
    assert terrain.tiles != generate_terrain(4, 6, 0.5, 50).tiles
    huge = 2**64 + 5  # stands for 64 bits of its entropy, as every terrain seed does
    assert settings.terrain_of(huge).tiles == generate_terrain(seed64(huge), 6, 0.5, 50).tiles


def test_terrain_settings_the_generator_refuses_are_named_before_any_terrain():
    TerrainSettings(roads=MAX_ROADS, candidates=1).check_generation()
    too_many = TerrainSettings(roads=MAX_ROADS + 1, candidates=1)  # the generator's bound
    with pytest.raises(ValueError, match=f"roads must be an integer >= 1 and <= {MAX_ROADS}"):
        too_many.check_generation()
    with pytest.raises(ValueError, match="roads x candidates must be at most"):
        TerrainSettings(roads=1000, candidates=MAX_SEARCH_TILES).check_generation()


def test_a_saved_config_with_bad_parts_is_refused_naming_the_part():
    data = TrainConfig().to_dict()
    data["lifetime"] = {**data["lifetime"], "maximum": 1.0}
    with pytest.raises(ValueError, match="lifetime maximum must be at least initial"):
        TrainConfig.from_dict(data)
    data = TrainConfig().to_dict()
    data["terrain"] = {**data["terrain"], "straight_ratio": "0.4"}
    with pytest.raises(ValueError, match="terrain straight_ratio"):
        TrainConfig.from_dict(data)
    assert LifetimeSettings().schedule().lifetime == LifetimeSettings().initial


@pytest.mark.parametrize("fitness", [0, False, 1.5])
def test_a_fitness_that_is_not_text_is_refused_not_read_as_the_preset(fitness):
    with pytest.raises(ValueError, match="fitness must be a preset name or coefficients"):
        TrainConfig(fitness=fitness)


def test_an_empty_fitness_is_refused_not_read_as_the_preset():
    with pytest.raises(ValueError, match="unknown fitness ''"):
        TrainConfig(fitness="")


@pytest.mark.parametrize("layers", [(), (6,)])
def test_layers_of_fewer_than_two_sizes_are_a_value_error(layers):
    with pytest.raises(ValueError, match="layers must list 2 to"):
        TrainConfig(layers=layers)
    # A run header's layers retyped to {} once raised IndexError (found by benches/fuzz.py).
    stored = {**TrainConfig().to_dict(), "layers": {}}
    with pytest.raises(ValueError, match="layers must list 2 to"):
        TrainConfig.from_dict(stored)


SEVEN = RaySettings((-90.0, -45.0, -20.0, 0.0, 20.0, 45.0, 90.0), 60.0)


def test_the_rays_are_in_the_header_only_when_not_the_papers_five():
    assert "rays" not in TrainConfig.paper().to_dict()
    five = TrainConfig(rays=RaySettings(range=40), layers=(6, 5, 2))  # the paper's five
    assert "rays" not in five.to_dict()
    assert TrainConfig().to_dict()["rays"] == {  # a new run's nine
        "angles": [-90, -45, -30, -15, 0, 15, 30, 45, 90],
        "range": 40,
    }
    config = TrainConfig(rays=SEVEN, layers=(8, 5, 2))
    data = config.to_dict()
    assert data["rays"] == {"angles": [-90, -45, -20, 0, 20, 45, 90], "range": 60}
    assert TrainConfig.from_dict(data) == config
    assert config.sensors.inputs == 8 and config.sensors.range == 60.0
    assert TrainConfig.with_rules(rays=SEVEN).sensors.inputs == 15  # 7 rays, speed, rules


def test_layers_that_do_not_read_the_rays_are_refused_naming_them():
    with pytest.raises(ValueError, match=r"the 8 inputs of .* with 7 rays \(--rays=-90,-45,-20"):
        TrainConfig(rays=SEVEN)
    with pytest.raises(ValueError, match=r"rays must be gacar\.sensors\.RaySettings, got dict"):
        TrainConfig(rays=SEVEN.to_dict())  # type: ignore[arg-type]


def test_stored_rays_are_read_strictly():
    data = TrainConfig(rays=SEVEN, layers=(8, 5, 2)).to_dict()
    for rays, message in [
        ({"angles": [0.0], "range": 40.0, "more": 1}, "rays must be a mapping of angles"),
        ({"angles": "0", "range": 40.0}, "ray angles must be a list of degrees"),
        ({"angles": [0.0, 0.0], "range": 40.0}, "ray angles must differ"),
        ([0.0], "rays must be a mapping of angles"),
    ]:
        with pytest.raises(ValueError, match=message):
            TrainConfig.from_dict({**data, "rays": rays})
