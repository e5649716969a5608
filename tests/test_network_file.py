"""Network JSON files: exact round trip, and clear errors for anything else."""

from __future__ import annotations

import hashlib
import json
import struct
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import gacar
from gacar._core import genome_size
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
        (lambda d: {**d, "version": 3}, "newer than this gacar reads"),
        (
            lambda d: {**d, "rays": {"angles": [0], "range": 40}},
            "version-1 network file holds no rays",
        ),
        (
            lambda d: {**d, "version": 2, "rays": {"angles": [0]}},
            "rays must be a mapping of angles",
        ),
        (lambda d: {**d, "layers": [6, 4, 2]}, "must have shape"),
        (lambda d: {**d, "layers": [6]}, "layers must be 2 to"),
        (lambda d: {**d, "activation": "relu"}, "unsupported"),
        (lambda d: {**d, "biases": d["biases"][:1]}, "2 layers of weights expected"),
        (lambda d: {**d, "weights": [[["x"] * 6] * 5, d["weights"][1]]}, "must be JSON numbers"),
        (lambda d: {**d, "weights": [d["weights"][0][:4], d["weights"][1]]}, "5 rows of 6"),
        (lambda d: {**d, "sha256": 42}, "sha256 must be 64 lowercase hexadecimal digits"),
        (lambda d: {**d, "sha256": "AB" * 32}, "sha256 must be 64 lowercase hexadecimal"),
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


# --- what a weight may be -----------------------------------------------------------------


def _edited(tmp_path, change, *, keep_digest: bool = True) -> str:
    """Saves a network, applies ``change`` to its decoded document, writes it back (without
    its digest unless ``keep_digest``) and returns the error message of loading it."""
    save_network(tmp_path / "n.json", _genome(), (6, 5, 2))
    document = json.loads((tmp_path / "n.json").read_text())
    change(document)
    if not keep_digest:
        del document["sha256"]
    (tmp_path / "bad.json").write_text(json.dumps(document))
    with pytest.raises(NetworkFileError) as caught:
        load_network(tmp_path / "bad.json")
    return str(caught.value)


def _set(layer: int, row: int, column: int, value):
    def change(document):
        document["weights"][layer][row][column] = value

    return change


@pytest.mark.parametrize("keep_digest", [True, False])
@pytest.mark.parametrize(
    ("value", "kind"),
    [("0.5", 'a string, "0.5"'), (True, "a boolean, true"), (None, "null;")],
)
def test_weights_that_are_not_json_numbers_are_refused(tmp_path, value, kind, keep_digest):
    message = _edited(tmp_path, _set(1, 1, 3, value), keep_digest=keep_digest)
    assert f"weights[1][1][3] (layer 2) is {kind}" in message
    assert "must be JSON numbers, not strings or booleans" in message


def test_biases_that_are_strings_are_refused_naming_the_bias(tmp_path):
    def change(document):
        document["biases"][0][4] = "0.5"

    message = _edited(tmp_path, change)
    assert 'biases[0][4] (layer 1) is a string, "0.5"' in message


def test_a_401_digit_weight_is_out_of_float32_range_not_an_overflow(tmp_path):
    message = _edited(tmp_path, _set(0, 2, 0, -(10**400)))
    assert "weights[0][2][0] (layer 1) is out of float32 range" in message
    assert "an integer of 401 digits" in message
    assert f"magnitude at most {float(np.finfo(np.float32).max)!r}" in message


def test_an_integer_too_long_to_convert_is_one_clear_error(tmp_path):
    # Longer than Python's 4300-digit limit of int(str), at which json.loads raises a bare
    # ValueError: the loader names the length instead.
    save_network(tmp_path / "n.json", _genome(), (6, 5, 2))
    document = json.loads((tmp_path / "n.json").read_text())
    document["biases"][0][0] = "@"
    (tmp_path / "n.json").write_text(json.dumps(document).replace('"@"', "9" * 5000))
    with pytest.raises(NetworkFileError, match="an integer of 5000 digits, far outside float32"):
        load_network(tmp_path / "n.json")


@pytest.mark.parametrize(
    ("literal", "why"),
    [("1e39", "out of float32 range (1e+39)"), ("1e400", "not finite (inf)"),
     ("NaN", "not finite (nan)"), ("-Infinity", "not finite (-inf)")],
)  # fmt: skip
def test_numbers_outside_float32_are_refused(tmp_path, literal, why):
    save_network(tmp_path / "n.json", _genome(), (6, 5, 2))
    document = json.loads((tmp_path / "n.json").read_text())
    document["weights"][0][0][1] = "@"
    text = json.dumps(document).replace('"@"', literal)
    (tmp_path / "n.json").write_text(text)
    with pytest.raises(NetworkFileError) as caught:
        load_network(tmp_path / "n.json")
    assert f"weights[0][0][1] (layer 1) is {why}" in str(caught.value)


def test_whole_and_float64_numbers_are_rounded_to_float32(tmp_path):
    save_network(tmp_path / "n.json", _genome(), (6, 5, 2))
    document = json.loads((tmp_path / "n.json").read_text())
    del document["sha256"]
    document["weights"][0][0][:3] = [1, -(2**24 + 1), 0.1]
    (tmp_path / "n.json").write_text(json.dumps(document))
    genome = load_network(tmp_path / "n.json").genome
    assert genome[:3].tolist() == [1.0, float(np.float32(-(2**24 + 1))), float(np.float32(0.1))]


# --- the digest ---------------------------------------------------------------------------


def _canonical_sha256(document: dict) -> str:
    """The module docstring's digest, computed here from the document's own numbers."""
    values = []
    for w, b in zip(document["weights"], document["biases"], strict=True):
        values += [x for row in w for x in row] + b
    layers = document["layers"]
    data = struct.pack(f"<{len(layers)}I", *layers) + struct.pack(f"<{len(values)}f", *values)
    return hashlib.sha256(data).hexdigest()


def test_a_saved_network_carries_the_sha256_of_its_values(tmp_path):
    save_network(tmp_path / "n.json", _genome(3), (6, 5, 2))
    document = json.loads((tmp_path / "n.json").read_text())
    assert document["sha256"] == _canonical_sha256(document)


def test_an_altered_weight_is_refused_as_altered_or_corrupted(tmp_path):
    def change(document):
        row = document["weights"][0][3]
        row[5] = float(np.nextafter(np.float32(row[5]), np.float32(np.inf)))  # one bit

    message = _edited(tmp_path, change)
    assert "do not match the file's sha256 digest" in message
    assert "altered or corrupted" in message
    assert "remove its 'sha256' field" in message


def test_a_changed_bias_or_layer_order_is_caught_too(tmp_path):
    def swap(document):
        document["biases"][1].reverse()

    assert "altered or corrupted" in _edited(tmp_path, swap)


def test_reformatted_text_and_edited_meta_keep_the_digest_valid(tmp_path):
    genome = _genome(4)
    save_network(tmp_path / "n.json", genome, (6, 5, 2), {"generation": 1})
    document = json.loads((tmp_path / "n.json").read_text())
    document["meta"] = {"note": "renamed"}
    text = json.dumps(document, separators=(",", ":")).replace("e-", "E-")
    (tmp_path / "n.json").write_text(text)
    network = load_network(tmp_path / "n.json")
    np.testing.assert_array_equal(network.genome.view(np.uint32), genome.view(np.uint32))
    assert network.meta == {"note": "renamed"}


def test_a_file_without_a_digest_loads_unchecked_and_silently(tmp_path):
    """Files written before the digest existed: no check, no warning."""
    genome = _genome(5)
    save_network(tmp_path / "n.json", genome, (6, 5, 2))
    document = json.loads((tmp_path / "n.json").read_text())
    del document["sha256"]
    document["weights"][1][0][0] = 0.25  # an edit no digest vouches for
    (tmp_path / "n.json").write_text(json.dumps(document, indent=1))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        network = load_network(tmp_path / "n.json")
    assert network.genome[35] == np.float32(0.25)  # layer 2's first weight
    np.testing.assert_array_equal(network.genome[:35], genome[:35])


SEVEN = gacar.RaySettings((-90.0, -45.0, -20.0, 0.0, 20.0, 45.0, 90.0), 60.0)


def _seven_genome() -> np.ndarray:
    return np.linspace(-1, 1, gacar.genome_size((8, 5, 2)), dtype=np.float32)


def test_a_network_of_other_rays_is_version_2_and_round_trips_them(tmp_path):
    genome = _seven_genome()
    save_network(tmp_path / "n.json", genome, (8, 5, 2), {"note": 1}, SEVEN)
    document = json.loads((tmp_path / "n.json").read_text())
    assert document["version"] == 2
    assert document["rays"] == {"angles": [-90, -45, -20, 0, 20, 45, 90], "range": 60}
    network = load_network(tmp_path / "n.json")
    assert network.rays == SEVEN and network.layers == (8, 5, 2)
    assert network.genome.tobytes() == genome.tobytes()
    # The digest: SHA-256 of the network's own digest, then b"rays", the count (uint32)
    # and the angles and the range (float64), as docs/formats.md says.
    own = hashlib.sha256(struct.pack("<3I", 8, 5, 2) + genome.astype("<f4").tobytes())
    rays = b"rays" + struct.pack("<I", 7) + struct.pack("<8d", *SEVEN.angles, 60.0)
    assert document["sha256"] == hashlib.sha256(own.digest() + rays).hexdigest()


def test_a_network_of_the_default_rays_is_version_1_without_them(tmp_path):
    save_network(tmp_path / "n.json", _genome(), (6, 5, 2))
    document = json.loads((tmp_path / "n.json").read_text())
    assert document["version"] == 1 and "rays" not in document
    assert document["sha256"] == _canonical_sha256(document)  # the digest it always had
    assert load_network(tmp_path / "n.json").rays == gacar.RaySettings()


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d["rays"].update(range=40.0), "altered or corrupted"),
        (lambda d: d["rays"]["angles"].reverse(), "altered or corrupted"),
        (lambda d: d.pop("rays"), "a version-2 network file holds its rays"),
        (lambda d: d.update(version=1), "a version-1 network file holds no rays"),
        (lambda d: d["rays"].update(range=float("nan")), "ray range must be a number"),
        (lambda d: d["rays"].update(angles=[0, 0]), "ray angles must differ"),
        (lambda d: d["rays"].update(extra=1), "rays must be a mapping of angles and range"),
    ],
)
def test_edited_rays_are_refused_in_one_line(tmp_path, edit, message):
    save_network(tmp_path / "n.json", _seven_genome(), (8, 5, 2), None, SEVEN)
    document = json.loads((tmp_path / "n.json").read_text())
    edit(document)
    (tmp_path / "n.json").write_text(json.dumps(document))
    with pytest.raises(NetworkFileError, match=message) as caught:
        load_network(tmp_path / "n.json")
    assert "\n" not in str(caught.value)


def test_a_graph_network_of_other_rays_reads_their_inputs(tmp_path):
    graph = gacar.Graphs([([("tanh", "sum", 0.5, 1.0, [(7, 2.0)])], [8, 8])], inputs=8)
    save_network(tmp_path / "g.json", graph, (), {}, SEVEN)
    network = load_network(tmp_path / "g.json")
    assert network.rays == SEVEN and network.genome.inputs == 8
    with pytest.raises(NetworkFileError, match=r"graph inputs must be 6 \(the cars' sensors\)"):
        save_network(tmp_path / "h.json", graph, ())  # 8 inputs, default rays
    document = json.loads((tmp_path / "g.json").read_text())
    document["rays"]["angles"] = [0.0]  # 2 inputs, or 9 with the rule channels
    (tmp_path / "g.json").write_text(json.dumps(document))
    with pytest.raises(NetworkFileError, match=r"graph inputs must be 2 \(1 ray and the speed"):
        load_network(tmp_path / "g.json")


def test_a_layered_network_must_take_the_inputs_of_its_rays(tmp_path):
    genome = np.zeros(genome_size((8, 5, 2)), np.float32)
    with pytest.raises(NetworkFileError, match=r"first \(the inputs\) must be 6 \(the cars'"):
        save_network(tmp_path / "n.json", genome, (8, 5, 2))  # 8 inputs, the paper's rays
    assert not (tmp_path / "n.json").exists()
    save_network(tmp_path / "n.json", genome, (8, 5, 2), {}, SEVEN)
    save_network(
        tmp_path / "r.json", np.zeros(genome_size((15, 8, 2)), np.float32), (15, 8, 2), {}, SEVEN
    )  # fmt: skip  (roads with rules: 7 + 1 + 7 inputs)
    document = json.loads((tmp_path / "n.json").read_text())
    document["rays"]["angles"] = [-90, -45, -30, -15, 0, 15, 30, 45, 90]  # 10 inputs
    (tmp_path / "n.json").write_text(json.dumps(document))
    with pytest.raises(NetworkFileError, match=r"must be 10 \(9 rays and the speed\) or 17"):
        load_network(tmp_path / "n.json")
