"""``import gacar`` gives the user-level API, without loading matplotlib."""

from __future__ import annotations

import importlib.metadata
import subprocess
import sys

import gacar


def test_every_public_name_is_importable_from_gacar():
    assert len(set(gacar.__all__)) == len(gacar.__all__)
    namespace: dict[str, object] = {}
    exec("from gacar import *", namespace)  # an AttributeError names a missing name
    assert set(gacar.__all__) <= namespace.keys()
    for name in gacar.__all__:  # classes and functions are gacar's own, not a library's
        value = getattr(gacar, name)
        if callable(value):
            assert value.__module__.split(".")[0] == "gacar", name
    for name in ("generate_terrain", "load_run", "train", "save_network", "load_network"):
        assert name in gacar.__all__
    assert gacar.__version__ == importlib.metadata.version("gacar")


def test_the_front_door_trains_and_tests_a_network(tmp_path):
    config = gacar.TrainConfig(
        generations=2,
        terrain=gacar.config.TerrainSettings(roads=5, candidates=100),
        validation_terrains=2,
        ga=gacar.ga.GAConfig(population=8),
    )
    trainer = gacar.train(config)
    path = tmp_path / "net.json"
    gacar.save_network(path, trainer.best_genome, config.layers, rays=config.rays)
    network = gacar.load_network(path)
    assert network.rays == config.rays and network.layers == (10, 5, 2)  # the nine rays
    report = gacar.test_network(
        network.genome, network.layers, terrains=2, roads=5, candidates=100, rays=network.rays
    )
    assert report.terrains == 2 and report.rays == config.rays


#: Libraries of optional features that neither ``import gacar`` nor loading a run may
#: import: the charts, NEAT, Ray, CMA-ES, CasADi.
HEAVY = ("matplotlib", "neat", "ray", "cma", "casadi")


def test_importing_gacar_and_loading_a_run_load_no_heavy_library(tmp_path):
    run = tmp_path / "run"
    small = ["--quiet", "--generations", "1", "--population", "4", "--roads", "4",
             "--candidates", "50", "--validation-terrains", "0", "--out", str(run)]  # fmt: skip
    subprocess.run([sys.executable, "-m", "gacar.cli", "train", *small], check=True)
    loaded = f"[m for m in {HEAVY} if m in sys.modules]"
    code = f"import sys, gacar; a = {loaded}; gacar.load_run({str(run)!r}); print(a, {loaded})"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[] []"
