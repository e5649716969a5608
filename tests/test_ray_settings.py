"""The rays as a run setting: RaySettings' checks, its dict form, the core's sensors it
gives (the default ones bit for bit), and rule_sensors with other rays."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gacar._core import SensorConfig
from gacar.rules import RULE_CHANNELS, rule_sensors
from gacar.sensors import MAX_RAY_RANGE, MAX_RAYS, RaySettings


def test_the_default_rays_are_the_cores_default_sensors_bit_for_bit():
    rays = RaySettings()
    assert rays.is_paper and rays.count == 5
    assert rays.config().angles == SensorConfig().angles
    assert rays.config().range == SensorConfig().range
    # The same angles written out in degrees round to the core's default too.
    spelled = RaySettings((-90, -45, 0, 45, 90), 40)
    assert spelled.is_paper and spelled.config().angles == SensorConfig().angles
    assert [float(np.float32(math.radians(a))) for a in rays.angles] == SensorConfig().angles


def test_other_rays_give_their_angles_range_and_inputs():
    rays = RaySettings((-90, -45, -20, 0, 20, 45, 90), 80)
    sensors = rays.config(["speed_limit"])
    assert not rays.is_paper and rays.count == 7
    assert sensors.range == 80.0
    assert sensors.angles == [float(np.float32(math.radians(a))) for a in rays.angles]
    assert sensors.inputs == 7 + 1 + SensorConfig(channels=["speed_limit"]).inputs - 6


def test_rule_sensors_take_the_rays():
    rays = RaySettings((0.0,), 60.0)
    assert rule_sensors(None, rays).inputs == 2
    assert rule_sensors(True, rays).channels == list(RULE_CHANNELS)
    assert rule_sensors(True).angles == SensorConfig().angles


def test_dict_form_round_trips_and_is_strict():
    rays = RaySettings((-30, 0.0, 30), 55.5)
    assert RaySettings.from_dict(rays.to_dict()) == rays
    assert rays.to_dict() == {"angles": [-30.0, 0.0, 30.0], "range": 55.5}
    for bad in ({"angles": [0.0]}, {"angles": [0.0], "range": 40, "x": 1}, [0.0], None):
        with pytest.raises(ValueError, match="rays must be a mapping of angles and range"):
            RaySettings.from_dict(bad)
    with pytest.raises(ValueError, match="ray angles must be a list"):
        RaySettings.from_dict({"angles": "0", "range": 40})


@pytest.mark.parametrize(
    "angles",
    [(), tuple(range(MAX_RAYS + 1)), (math.nan,), (math.inf,), (181,), (True,), ("0",), "0"],
)
def test_bad_angles_are_refused(angles):
    with pytest.raises(ValueError, match="ray angles must be 1 to 64 numbers of degrees"):
        RaySettings(angles)


def test_an_angle_twice_is_refused_minus_zero_included():
    with pytest.raises(ValueError, match="must differ"):
        RaySettings((0.0, -0.0))
    assert math.copysign(1.0, RaySettings((-0.0,)).angles[0]) == 1.0


@pytest.mark.parametrize("reach", [0, -1, math.nan, math.inf, MAX_RAY_RANGE * 2, True, "40"])
def test_bad_ranges_are_refused(reach):
    with pytest.raises(ValueError, match="ray range must be a number of metres above 0"):
        RaySettings(range=reach)


def test_parse_takes_degrees_or_a_count():
    assert RaySettings.parse("-90,-45,0,45,90").is_paper
    assert RaySettings.parse("7", 80).angles == (-90.0, -60.0, -30.0, 0.0, 30.0, 60.0, 90.0)
    assert RaySettings.parse("1").angles == (0.0,)
    assert RaySettings.parse(" -20 , 20 ").angles == (-20.0, 20.0)
    refused = [
        ("x", "ray angle 'x' is not a number"),
        ("0", "1 to 64"),
        ("10,10", "must differ"),
        ("", "ray angle '' is not a number"),
    ]
    for text, message in refused:
        with pytest.raises(ValueError, match=message) as info:
            RaySettings.parse(text)
        assert "--rays takes comma-separated degrees" in str(info.value)


def test_angles_text_is_what_parse_reads_back():
    assert RaySettings().angles_text == "-90,-45,0,45,90"
    rays = RaySettings((-90, -22.5, 0, 22.5, 90), 60)
    assert rays.angles_text == "-90,-22.5,0,22.5,90"
    assert RaySettings.parse(rays.angles_text, 60) == rays
