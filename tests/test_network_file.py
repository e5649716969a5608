"""Network JSON files: exact round trip, and clear errors for anything else."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import gacar
from gacar.network_file import NetworkFileError, load_network, save_network


def _genome(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return (rng.standard_normal(47) * 10.0 ** rng.integers(-30, 30, 47)).astype(np.float32)


def test_round_trip_is_bit_identical(tmp_path):
    genome = _genome()
    save_network(tmp_path / "n.json", genome, (6, 5, 2), {"generation": 3, "fitness": 1.5})
    network = load_network(tmp_path / "n.json")
    assert network.genome.dtype == np.float32
    np.testing.assert_array_equal(network.genome.view(np.uint32), genome.view(np.uint32))
    assert network.layers == (6, 5, 2) and network.activation == "tanh"
    assert network.meta == {"generation": 3, "fitness": 1.5}
    document = json.loads((tmp_path / "n.json").read_text())
    assert document["format"] == "gacar-network" and document["version"] == 1
    # Weights are stored row-major (out x in) per layer, as the genome lays them out.
    assert document["weights"][0][1][0] == float(genome[6])
    assert document["biases"][1] == [float(genome[45]), float(genome[46])]


def test_a_loaded_network_drives_like_the_original(tmp_path):
    from tracks import corridor

    genome = np.random.default_rng(1).uniform(-1, 1, (1, 47)).astype(np.float32)
    save_network(tmp_path / "n.json", genome[0], (6, 5, 2))
    loaded = load_network(tmp_path / "n.json").genome[None]
    sim = gacar.Simulator(corridor())
    a, b = sim.evaluate(genome), sim.evaluate(loaded)
    np.testing.assert_array_equal(a.distance, b.distance)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: {**d, "format": "other"}, "not a gacar network file"),
        (lambda d: {**d, "version": 2}, "newer than this gacar reads"),
        (lambda d: {**d, "layers": [6, 4, 2]}, "must have shape"),
        (lambda d: {**d, "layers": [6]}, "layers must be two or more"),
        (lambda d: {**d, "activation": "relu"}, "unsupported"),
        (lambda d: {**d, "biases": d["biases"][:1]}, "2 layers of weights expected"),
        (lambda d: {**d, "weights": [[["x"] * 6] * 5, d["weights"][1]]}, "must be numbers"),
        (lambda d: [1, 2, 3], "not a gacar network file"),
    ],
)
def test_bad_documents_raise_network_file_error(tmp_path, edit, message):
    save_network(tmp_path / "n.json", _genome(), (6, 5, 2))
    document = json.loads((tmp_path / "n.json").read_text())
    (tmp_path / "bad.json").write_text(json.dumps(edit(document)))
    with pytest.raises(NetworkFileError, match=message):
        load_network(tmp_path / "bad.json")


def test_non_finite_weights_in_the_file_are_refused(tmp_path):
    save_network(tmp_path / "n.json", _genome(), (6, 5, 2))
    text = (tmp_path / "n.json").read_text().replace("[\n   [\n    ", "[\n   [\n    NaN, ", 1)
    (tmp_path / "n.json").write_text(text)
    with pytest.raises(NetworkFileError):
        load_network(tmp_path / "n.json")


def test_saving_checks_the_genome(tmp_path):
    with pytest.raises(ValueError, match="float32 of shape"):
        save_network(tmp_path / "n.json", np.zeros(46, np.float32), (6, 5, 2))
    with pytest.raises(ValueError, match="finite"):
        save_network(tmp_path / "n.json", np.full(47, np.nan, np.float32), (6, 5, 2))


@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_truncated_or_flipped_files_never_crash_the_loader(tmp_path_factory, data):
    folder = tmp_path_factory.mktemp("fuzz")
    save_network(folder / "n.json", _genome(2), (6, 5, 2))
    raw = bytearray((folder / "n.json").read_bytes())
    cut = data.draw(st.integers(0, len(raw)))
    raw = raw[:cut]
    for _ in range(data.draw(st.integers(0, 3))):
        if raw:
            i = data.draw(st.integers(0, len(raw) - 1))
            raw[i] ^= data.draw(st.integers(1, 255))
    (folder / "m.json").write_bytes(bytes(raw))
    try:
        network = load_network(folder / "m.json")
    except NetworkFileError:
        return
    assert network.genome.shape == (47,)
