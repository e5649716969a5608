"""Runs without rules keep their bits: the default run's and the paper's first
generations (genomes, fitness, every measurement) hash to the digests gacar 0.3 gave
before roads with rules existed (computed at commit 3d5f2d2, the last one without them).
A change that moves these digests changes trajectories: it bumps the run-file version and
renews the digests in the same commit. A change of a default renews only the digest of
the run whose settings it changes, and the run of the old settings keeps the old digest
(the nine-ray default: ``default`` renewed, ``default-five`` the digest it had)."""

from __future__ import annotations

import hashlib
from dataclasses import replace

import numpy as np
import pytest

import gacar
from gacar.config import LifetimeSettings
from gacar.sensors import PAPER_RAYS
from gacar.simulator import MEASUREMENTS

GOLDEN = {
    # Changed with the nine-ray default of a new run (issue 20: gacar.sensors.DEFAULT_RAYS,
    # 10-5-2 networks); until then b5ce5004...6a7e36, which "default-five" keeps.
    "default": "b3f4cda33ad14038c95ede8c2cd2f337a1a032dc0669f70a4b5b530a6f0296d4",
    "default-five": "b5ce5004592e917782b01f901f1c931cfa5371a51668ad772a6db83f4f6a7e36",
    "paper": "e6de0c90a5642f70e1fb7da48b351bd65c192c8ff8587f01d3cc23200b8512ac",
}
#: A new run's nine rays as its header holds them.
NINE = {"angles": [-90.0, -45.0, -30.0, -15.0, 0.0, 15.0, 30.0, 45.0, 90.0], "range": 40.0}
#: The default run as it was before issue 20 changed its lifetime: the digest is about
#: trajectories, not defaults.
DEFAULT = gacar.TrainConfig(generations=4, lifetime=LifetimeSettings())


def digest(config: gacar.TrainConfig) -> str:
    h = hashlib.sha256()
    trainer = gacar.Trainer(config)
    for _ in range(config.generations):
        generation = trainer.step()
        h.update(np.ascontiguousarray(generation.genomes).tobytes())
        h.update(generation.fitness.tobytes())
        for evaluation in generation.evaluations:
            for name in MEASUREMENTS:
                h.update(np.ascontiguousarray(getattr(evaluation, name)).tobytes())
    return h.hexdigest()


@pytest.mark.parametrize(
    ("name", "config"),
    [
        ("default", DEFAULT),
        # The same run sensing the paper's five rays: the bits every run gave before.
        ("default-five", replace(DEFAULT, rays=PAPER_RAYS, layers=(6, 5, 2))),
        ("paper", gacar.TrainConfig.paper(generations=4)),
    ],
)
def test_runs_without_rules_give_the_bits_they_gave_before_rules(name, config):
    assert digest(config) == GOLDEN[name]
    assert "rules" not in config.to_dict()["terrain"]


def test_the_default_runs_header_holds_its_nine_rays_and_the_papers_none():
    header = DEFAULT.to_dict()
    assert header["rays"] == NINE and header["layers"] == [10, 5, 2]
    assert gacar.TrainConfig.from_dict(header) == DEFAULT
    for five in (gacar.TrainConfig.paper(), gacar.TrainConfig.with_rules()):
        assert "rays" not in five.to_dict()  # the header it always had


def test_an_old_header_without_rays_still_loads_as_the_papers_five():
    old = {k: v for k, v in DEFAULT.to_dict().items() if k != "rays"}
    old["layers"] = [6, 5, 2]  # a header from before the rays were a setting
    config = gacar.TrainConfig.from_dict(old)
    assert config.rays == PAPER_RAYS and config.rays.angles == (-90, -45, 0, 45, 90)
    assert config.layers == (6, 5, 2) and config.sensors.inputs == 6
    assert "rays" not in config.to_dict()  # and it writes back as it was
    with pytest.raises(ValueError, match="layers must start with the 6 inputs"):
        gacar.TrainConfig.from_dict({**old, "layers": [10, 5, 2]})
