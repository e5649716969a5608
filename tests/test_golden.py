"""Runs without rules keep their bits: the default run's and the paper's first
generations (genomes, fitness, every measurement) hash to the digests gacar 0.3 gave
before roads with rules existed (computed at commit 3d5f2d2, the last one without them).
A change that moves these digests changes trajectories: it bumps the run-file version and
renews the digests in the same commit."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

import gacar
from gacar.config import LifetimeSettings
from gacar.simulator import MEASUREMENTS

GOLDEN = {
    "default": "b5ce5004592e917782b01f901f1c931cfa5371a51668ad772a6db83f4f6a7e36",
    "paper": "e6de0c90a5642f70e1fb7da48b351bd65c192c8ff8587f01d3cc23200b8512ac",
}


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
        # The default run as it was before issue 20 changed its lifetime: the digest is
        # about trajectories, not defaults.
        ("default", gacar.TrainConfig(generations=4, lifetime=LifetimeSettings())),
        ("paper", gacar.TrainConfig.paper(generations=4)),
    ],
)
def test_runs_without_rules_give_the_bits_they_gave_before_rules(name, config):
    assert digest(config) == GOLDEN[name]
    assert "rules" not in config.to_dict()["terrain"]
    assert "rays" not in config.to_dict()  # the default rays: the header it always had
