"""Networks to and from self-describing JSON files.

A network file holds ``format`` (``"gacar-network"``), ``version``, the layer sizes, the
activation, every layer's weights (row-major, out x in) and biases as lists of numbers,
``sha256`` (the network's digest, below) and ``meta`` (where it came from: run,
generation, fitness). Each float32 is written as the float64 of the same value, which JSON
round-trips exactly, so a network loads back bit for bit.

Weights and biases must be JSON numbers: a string (``"0.5"``), a boolean (``true``) or
``null`` is refused, not converted, named by its place in the file (``weights[0][2][1]``:
layer 1, row 2, column 1, counted from 0 as JSON indexes). A number (integer or not) is
rounded to the nearest float32 and must be finite and of magnitude at most float32's
largest (about 3.4e38): NaN, infinities and larger numbers (such as a 401-digit integer)
are refused, named the same way.

**Graph networks** (NEAT's, :mod:`gacar.networks`): instead of ``layers``,
``activation``, ``weights`` and ``biases`` the file holds ``graph``: ``{"inputs": 6,
"outputs": [slot, slot], "nodes": [{"activation", "aggregation", "bias", "response",
"links": [[slot, weight], ...]}, ...]}``, nodes in evaluation order (slots ``0..5`` the
sensors, slot ``6 + k`` node ``k``), numbers checked as above, the graph checked by the
core (a link to a later node, a cycle, is refused). Its ``sha256`` is
:func:`gacar.networks.graph_digest`.

**Digest.** ``sha256`` is the lowercase hex SHA-256 of the network's canonical bytes: the
layer sizes as little-endian uint32, then the genome as little-endian IEEE-754 float32, in
the genome's order (:mod:`gacar.simulator`: per layer its weights row-major, then its
biases). It is the digest of the values, not of the text, so re-indenting a file or
writing ``5e-1`` for ``0.5`` keeps it valid, while any changed weight, bias or layer size
is caught: :func:`load_network` refuses a file whose digest does not match, as altered or
corrupted since it was saved. In numpy::

    hashlib.sha256(np.asarray(layers, "<u4").tobytes() + genome.astype("<f4").tobytes())

``meta`` is not covered: it describes the network and may be edited freely. A file
without ``sha256`` (written by gacar before the field existed, or by hand) loads without
the check and without a warning: nothing is wrong with such a file, and a warning on
every older run folder's ``best_network.json`` would teach users to ignore warnings. To
edit a network's weights on purpose, drop its ``sha256`` (or save it again with
:func:`save_network`). The field is optional within version 1, so older gacar versions,
which ignore keys they do not know, still read the new files.

**Rays** (version 2): a network whose cars sense other rays than the paper's five of
40 m (``TrainConfig.rays``, :class:`gacar.sensors.RaySettings`) holds ``rays``:
``{"angles": [degrees, ...], "range": metres}``, and its file is version 2 (so that a
gacar from before the setting refuses it rather than drive the network with the wrong
rays); a network of the paper's five rays holds none and stays version 1, as before
(a new run's nine rays, ``TrainConfig()``'s, are other rays: its network file holds them). A
version-1 file holding ``rays`` is refused, and so is a version-2 file without them.
With ``rays``, ``sha256`` is the SHA-256 of the network's digest above (its 32 bytes)
followed by :func:`rays_bytes`, so the rays are covered too.
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass, field
from itertools import pairwise
from pathlib import Path
from typing import Any

import numpy as np

from gacar._core import MAX_LAYER_SIZE, MAX_LAYERS, SENSOR_CHANNELS, Graphs, genome_size
from gacar.checks import is_whole
from gacar.documents import check_format
from gacar.errors import NetworkFileError
from gacar.inputs import read_input
from gacar.networks import (
    COMMAND_OUTPUTS,
    MAX_GRAPH_ITEMS,
    Genome,
    graph_digest,
    graph_document,
)
from gacar.sensors import RaySettings

FORMAT = "gacar-network"
#: The newest version written and read: 2 holds ``rays`` (see the module docstring);
#: a network of the paper's five rays is written as version 1, as before.
VERSION = 2
#: The version of a file without ``rays``.
PLAIN_VERSION = 1
#: Largest file accepted: a network is a few kilobytes; this guards memory.
MAX_BYTES = 64 * 1024 * 1024
#: Key of the digest of the network's values (see the module docstring).
DIGEST = "sha256"
#: Longest integer literal read (float32's largest has 39 digits): a longer one is refused
#: while parsing, below Python's own 4300-digit limit of int(str), whose bare ValueError
#: would say nothing of weights. Shorter ones out of range are named where they stand.
MAX_INT_DIGITS = 4000
#: Most weights and biases of a layered network a file holds (read and written): as many
#: as a graph network's links (:data:`gacar.networks.MAX_GRAPH_ITEMS`). ``gacar test``
#: drives a network at every step of every test terrain, so the size is its time: a
#: network this large takes about a CPU second per terrain, one a hundred times larger
#: hours for the default hundred terrains.
MAX_GENOME = MAX_GRAPH_ITEMS
_FLOAT32_MAX = float(np.finfo(np.float32).max)
_HEX_DIGEST = re.compile(r"[0-9a-f]{64}")


@dataclass(frozen=True)
class Network:
    """A loaded network: its genome (float32) and layer sizes, or for a graph network the
    ``Graphs`` of one (layers ``()``, activation ``"graph"``: each node names its own),
    the metadata, and the ``rays`` its cars sense the roads with (the file's; without:
    the paper's five rays)."""

    genome: Genome
    layers: tuple[int, ...]
    activation: str = "tanh"
    meta: dict[str, Any] = field(default_factory=dict)
    rays: RaySettings = field(default_factory=RaySettings)


def save_network(
    path: str | Path,
    genome: Genome,
    layers: tuple[int, ...],
    meta: dict | None = None,
    rays: RaySettings | None = None,
) -> None:
    """Writes ``genome`` (laid out as :mod:`gacar.simulator` describes, or a ``Graphs``
    of one graph network, which ignores ``layers``) as JSON, with the ``rays`` its cars
    sense (None or the default: none written, a version-1 file as before); a ``path``
    that is a run file or a file another gacar is writing (through symlinks too) is
    refused with :class:`gacar.outputs.OutputRefused`, checked before anything is
    written."""
    if rays is not None and not isinstance(rays, RaySettings):
        raise ValueError(
            f"rays must be gacar.sensors.RaySettings or None, got {type(rays).__name__}"
        )
    stored = None if rays is None or rays.is_paper else rays
    if isinstance(genome, Graphs):
        _check_inputs(genome.inputs, stored or RaySettings(), "genome: graph inputs")
        digest = with_rays(graph_digest(genome), stored)
        _write(path, {"graph": graph_document(genome), DIGEST: digest}, meta, stored)
        return
    genome = np.asarray(genome)
    if genome.dtype != np.float32 or genome.shape != (genome_size(layers),):
        raise ValueError(
            f"genome must be float32 of shape ({genome_size(layers)},) for layers "
            f"{tuple(layers)}, got {genome.dtype} {genome.shape}"
        )
    if not np.all(np.isfinite(genome)):
        raise ValueError("genome must be finite")
    check_genome_size(layers)  # what the reader takes back
    _check_inputs(int(layers[0]), stored or RaySettings(), "layers: the first (the inputs)")
    weights, biases = [], []
    offset = 0
    for n_in, n_out in pairwise(layers):
        w = genome[offset : offset + n_in * n_out].reshape(n_out, n_in)
        offset += n_in * n_out
        b = genome[offset : offset + n_out]
        offset += n_out
        weights.append(w.astype(np.float64).tolist())
        biases.append(b.astype(np.float64).tolist())
    network = {
        "layers": [int(n) for n in layers],
        "activation": "tanh",
        "weights": weights,
        "biases": biases,
        DIGEST: network_digest(genome, layers, stored),
    }
    _write(path, network, meta, stored)


def _write(
    path: str | Path, network: dict[str, Any], meta: dict | None, rays: RaySettings | None
) -> None:
    # Never over a run file or a file being written (imported here: gacar.outputs knows
    # run folders, whose module writes network files).
    from gacar.outputs import NETWORK, refuse_gacar_data

    refuse_gacar_data(path, NETWORK)
    version = PLAIN_VERSION if rays is None else VERSION
    document = {"format": FORMAT, "version": version, **network}
    if rays is not None:
        document["rays"] = rays.to_dict()
    document["meta"] = meta or {}
    Path(path).write_text(json.dumps(document, indent=1) + "\n", encoding="utf-8")


def load_network(path: str | Path) -> Network:
    """Reads a network file; anything malformed raises :class:`NetworkFileError`."""
    path = Path(path)
    # A regular file only (a FIFO or a device is refused, never waited on), of at most
    # MAX_BYTES.
    data = read_input(path, "network file", NetworkFileError, MAX_BYTES)
    try:
        document = json.loads(data.decode("utf-8"), parse_int=_parse_int)
    except _HugeInteger as exc:
        raise NetworkFileError(
            f"{path}: holds an integer of {exc.digits} digits, far outside float32 range; "
            f"weights and biases must be finite numbers of magnitude at most {_FLOAT32_MAX!r}"
        ) from None
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:  # JSONDecodeError too
        raise NetworkFileError(f"{path}: not a gacar network file (not JSON: {exc})") from None
    return network_from_dict(document, str(path))


def network_digest(
    genome: np.ndarray, layers: tuple[int, ...], rays: RaySettings | None = None
) -> str:
    """The ``sha256`` of a network file: the hex SHA-256 of the layer sizes (little-endian
    uint32) followed by the genome (little-endian float32); of a file holding ``rays``,
    that digest with the rays (:func:`with_rays`)."""
    data = np.asarray(layers, "<u4").tobytes() + np.asarray(genome).astype("<f4").tobytes()
    return with_rays(hashlib.sha256(data).hexdigest(), rays)


def rays_bytes(rays: RaySettings) -> bytes:
    """The canonical bytes of ``rays`` in a digest: ``b"rays"``, their count as a
    little-endian uint32, then the angles (degrees) and the range (m) as little-endian
    float64."""
    count = np.asarray([rays.count], "<u4").tobytes()
    return b"rays" + count + np.asarray([*rays.angles, rays.range], "<f8").tobytes()


def with_rays(digest: str, rays: RaySettings | None) -> str:
    """The digest of a file whose network's own digest is ``digest`` (hex) and which
    holds ``rays`` (None: ``digest`` itself): the hex SHA-256 of the 32 bytes of
    ``digest`` followed by :func:`rays_bytes`."""
    if rays is None:
        return digest
    return hashlib.sha256(bytes.fromhex(digest) + rays_bytes(rays)).hexdigest()


class _HugeInteger(Exception):
    """An integer literal of more than :data:`MAX_INT_DIGITS` digits."""

    def __init__(self, digits: int) -> None:
        super().__init__(digits)
        self.digits = digits


def _parse_int(literal: str) -> int:
    digits = len(literal.lstrip("-"))
    if digits > MAX_INT_DIGITS:
        raise _HugeInteger(digits)
    return int(literal)


def check_genome_size(layers: Any, what: str = "layers") -> int:
    """The genome size of ``layers`` (sizes already checked as whole numbers), or a
    ``ValueError`` naming it and :data:`MAX_GENOME` when the network is larger."""
    sizes = [int(n) for n in layers]
    size = sum(a * b + b for a, b in pairwise(sizes))
    if size > MAX_GENOME:
        shown = tuple(sizes) if len(sizes) <= 8 else f"({sizes[0]}, ... {len(sizes)} sizes)"
        raise ValueError(
            f"{what} {shown} make a network of {size:,} weights and biases, more than the "
            f"{MAX_GENOME:,} a network file holds"
        )
    return size


def network_from_dict(document: Any, where: str = "network") -> Network:
    """Checks and converts a decoded network document."""
    check_format(
        document,
        fmt=FORMAT,
        version=VERSION,
        error=NetworkFileError,
        where=where,
        what="network file",
    )
    meta = document.get("meta", {})
    if not isinstance(meta, dict):
        raise NetworkFileError(f"{where}: meta must be a mapping")
    stored = _rays(document, where)
    rays = stored or RaySettings()
    if "graph" in document:
        graph = _graph(document, where, rays)
        _check_digest(document, with_rays(graph_digest(graph), stored), where)
        return Network(graph, (), "graph", meta, rays)
    layers = document.get("layers")
    if (
        not isinstance(layers, list)
        or not 2 <= len(layers) <= MAX_LAYERS
        or not all(is_whole(n) and 1 <= n <= MAX_LAYER_SIZE for n in layers)
    ):
        raise NetworkFileError(
            f"{where}: layers must be 2 to {MAX_LAYERS} sizes from 1 to {MAX_LAYER_SIZE}, "
            f"got {layers!r}"
        )
    try:
        check_genome_size(layers, f"{where}: layers")
    except ValueError as exc:
        raise NetworkFileError(str(exc)) from None
    _check_inputs(int(layers[0]), rays, f"{where}: layers' first (the inputs)")
    if document.get("activation") != "tanh":
        raise NetworkFileError(
            f"{where}: activation {document.get('activation')!r} unsupported (a layered "
            "network's is 'tanh'; a graph network names one per node)"
        )
    weights, biases = document.get("weights"), document.get("biases")
    pairs = list(pairwise(layers))
    if not isinstance(weights, list) or not isinstance(biases, list):
        raise NetworkFileError(f"{where}: weights and biases must be lists")
    if len(weights) != len(pairs) or len(biases) != len(pairs):
        raise NetworkFileError(f"{where}: {len(pairs)} layers of weights expected")
    parts = []
    for k, ((n_in, n_out), w, b) in enumerate(zip(pairs, weights, biases, strict=True)):
        w_arr = _numbers(w, (n_out, n_in), where, "weights", k)
        b_arr = _numbers(b, (n_out,), where, "biases", k)
        parts += [w_arr.reshape(-1), b_arr]
    genome = np.concatenate(parts)
    _check_digest(document, network_digest(genome, tuple(layers), stored), where)
    return Network(genome, tuple(layers), "tanh", meta, rays)


def _rays(document: dict, where: str) -> RaySettings | None:
    """The rays a document holds (version 2, which always holds them), or None for a
    version-1 document, which holds none."""
    if "rays" not in document:
        if document["version"] == VERSION:
            raise NetworkFileError(
                f"{where}: a version-{VERSION} network file holds its rays (a network of the "
                f"paper's five rays is version {PLAIN_VERSION})"
            )
        return None
    if document["version"] < VERSION:
        raise NetworkFileError(
            f"{where}: a version-{document['version']} network file holds no rays (a "
            f"network of other rays than the default is version {VERSION})"
        )
    try:
        return RaySettings.from_dict(document["rays"])
    except ValueError as exc:
        raise NetworkFileError(f"{where}: {exc}") from None


def driver_inputs(rays: RaySettings) -> tuple[int, int]:
    """The inputs a network driving with ``rays`` may read: the rays and the speed, or
    with every rule channel too (roads with rules)."""
    return rays.config().inputs, rays.config(SENSOR_CHANNELS).inputs


def _check_inputs(inputs: object, rays: RaySettings, what: str) -> None:
    """Refuses a network's input count (``what``: a graph's inputs, or a layered
    network's first layer) that is not one of ``rays``' cars' (:func:`driver_inputs`):
    such a network could not drive with the rays its file names."""
    plain, ruled = driver_inputs(rays)
    if type(inputs) is not int or inputs not in (plain, ruled):
        rays_named = f"{rays.count} ray{'s' if rays.count > 1 else ''}"
        sensors = "the cars' sensors" if rays.is_paper else f"{rays_named} and the speed"
        raise NetworkFileError(
            f"{what} must be {plain} ({sensors}) or {ruled} (with the rule channels), "
            f"got {_shown(inputs)}"
        )


#: What a graph network's document and each of its nodes hold.
_GRAPH_KEYS = frozenset({"inputs", "outputs", "nodes"})
_NODE_KEYS = frozenset({"activation", "aggregation", "bias", "response", "links"})


def _graph(document: dict, where: str, rays: RaySettings) -> Graphs:
    """The graph network of a document's ``graph`` (layout in :mod:`gacar.networks`),
    its inputs those of cars sensing ``rays``, every value checked and named by its JSON
    path, then by the core (feed-forward)."""
    graph = document["graph"]
    extra = {"layers", "activation", "weights", "biases"} & set(document)
    if extra:
        raise NetworkFileError(
            f"{where}: a graph network holds no {', '.join(sorted(extra))} (those are an MLP's)"
        )
    if not isinstance(graph, dict) or set(graph) != _GRAPH_KEYS:
        raise NetworkFileError(f"{where}: graph must be a mapping of inputs, outputs and nodes")
    nodes, outputs, inputs = graph["nodes"], graph["outputs"], graph["inputs"]
    _check_inputs(inputs, rays, f"{where}: graph inputs")
    if not isinstance(outputs, list) or len(outputs) != COMMAND_OUTPUTS:
        raise NetworkFileError(
            f"{where}: graph outputs must list {COMMAND_OUTPUTS} slots (throttle, steer)"
        )
    if not isinstance(nodes, list) or len(nodes) > MAX_GRAPH_ITEMS:
        raise NetworkFileError(f"{where}: graph nodes must be a list of at most {MAX_GRAPH_ITEMS}")
    specs = []
    linked = 0
    for k, node in enumerate(nodes):
        at = f"{where}: graph.nodes[{k}]"
        if not isinstance(node, dict) or set(node) != _NODE_KEYS:
            raise NetworkFileError(f"{at} must hold {', '.join(sorted(_NODE_KEYS))}")
        for key in ("activation", "aggregation"):
            if not isinstance(node[key], str):
                raise NetworkFileError(f"{at}.{key} must be a name, got {_shown(node[key])}")
        _check_number(node["bias"], f"{at}.bias")
        _check_number(node["response"], f"{at}.response")
        links = node["links"]
        if not isinstance(links, list):
            raise NetworkFileError(f"{at}.links must be a list of [slot, weight] pairs")
        linked += len(links)
        if linked > MAX_GRAPH_ITEMS:
            raise NetworkFileError(f"{where}: a graph network has at most {MAX_GRAPH_ITEMS} links")
        for j, link in enumerate(links):
            if not (isinstance(link, list) and len(link) == 2 and type(link[0]) is int):
                raise NetworkFileError(
                    f"{at}.links[{j}] must be [slot, weight] with a whole slot, got {_shown(link)}"
                )
            if not 0 <= link[0] < inputs + k:
                raise NetworkFileError(
                    f"{at}.links[{j}] reads slot {_shown(link[0])}; node {k} reads only the "
                    f"{inputs} inputs and the nodes before it, slots 0 to "
                    f"{inputs + k - 1} (a graph network is feed-forward, its nodes in "
                    "evaluation order)"
                )
            _check_number(link[1], f"{at}.links[{j}][1]")
        specs.append(
            (
                node["activation"],
                node["aggregation"],
                node["bias"],
                node["response"],
                [(slot, weight) for slot, weight in links],
            )
        )
    slots = inputs + len(nodes)
    if not all(type(slot) is int and 0 <= slot < slots for slot in outputs):
        raise NetworkFileError(
            f"{where}: graph outputs must be slots 0 to {slots - 1}, got {_shown(outputs)}"
        )
    try:
        return Graphs([(specs, outputs)], inputs, COMMAND_OUTPUTS)
    except (ValueError, TypeError, OverflowError) as exc:
        raise NetworkFileError(f"{where}: {exc}") from None


def _check_digest(document: dict, expected: str, where: str) -> None:
    """Refuses a document whose ``sha256`` is malformed or not ``expected``, its
    network's; a document without one is an older file and passes (see the module
    docstring)."""
    if DIGEST not in document:
        return
    stored = document[DIGEST]
    if not isinstance(stored, str) or not _HEX_DIGEST.fullmatch(stored):
        raise NetworkFileError(
            f"{where}: {DIGEST} must be 64 lowercase hexadecimal digits, got {_shown(stored)}"
        )
    if stored != expected:
        raise NetworkFileError(
            f"{where}: the network's numbers or structure do not match the file's {DIGEST} "
            "digest: the file was altered or corrupted after it was saved (to edit a "
            f"network on purpose, remove its {DIGEST!r} field)"
        )


def _numbers(value: Any, shape: tuple[int, ...], where: str, key: str, k: int) -> np.ndarray:
    """The float32 array of layer ``k``'s (from 0) ``key``: weights (``shape`` (out, in), a
    list of rows) or biases (``shape`` (out,)); every entry must be a JSON number in float32
    range. A bad entry is named by its JSON path, ``weights[k][row][column]``."""
    what = f"{where}: {key} of layer {k + 1}"
    rows = value if len(shape) == 2 else [value]
    width = shape[-1]
    if (
        not isinstance(value, list)
        or len(value) != shape[0]
        or not all(isinstance(row, list) and len(row) == width for row in rows)
    ):
        expected = f"{shape[0]} rows of {width} numbers" if len(shape) == 2 else f"{width} numbers"
        raise NetworkFileError(f"{what} must have shape {shape} ({expected}), got {_shape(value)}")
    for i, row in enumerate(rows):
        # Exact types: JSON numbers decode to int or float; bool is an int to Python.
        if all(type(x) is float or type(x) is int for x in row) and all(
            -_FLOAT32_MAX <= x <= _FLOAT32_MAX
            for x in row  # False for NaN
        ):
            continue
        for j, x in enumerate(row):
            index = f"[{i}][{j}]" if len(shape) == 2 else f"[{j}]"
            at = f"{where}: {key}[{k}]{index} (layer {k + 1})"
            _check_number(x, at)
    return np.array(rows, dtype=np.float64).reshape(shape).astype(np.float32)


def _check_number(x: Any, at: str) -> None:
    """Raises the error that says why ``x`` is not a weight."""
    accepted = (
        f"weights and biases must be finite JSON numbers of magnitude at most {_FLOAT32_MAX!r}"
    )
    if type(x) is not float and type(x) is not int:
        kind = {
            bool: "a boolean",
            str: "a string",
            type(None): "null",
            list: "a list",
            dict: "a mapping",
        }.get(type(x), type(x).__name__)
        shown = "" if x is None else f", {_shown(x)}"
        raise NetworkFileError(
            f"{at} is {kind}{shown}; weights and biases must be JSON numbers, "
            "not strings or booleans"
        )
    if x != x or x in (float("inf"), float("-inf")):
        raise NetworkFileError(f"{at} is not finite ({x}); {accepted}")
    if not -_FLOAT32_MAX <= x <= _FLOAT32_MAX:
        raise NetworkFileError(f"{at} is out of float32 range ({_shown(x)}); {accepted}")


def _shown(value: Any) -> str:
    """``value`` as JSON, shortened: a 401-digit integer is named by its length."""
    if type(value) is int and len(str(abs(value))) > 20:
        return f"an integer of {len(str(abs(value)))} digits"
    text = json.dumps(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _shape(value: Any) -> str:
    """What a malformed weight list looks like: a shape, or the type found."""
    if not isinstance(value, list):
        return type(value).__name__
    lengths = [len(row) if isinstance(row, list) else None for row in value]
    if all(n is None for n in lengths):
        return f"({len(value)},)"
    if len(set(lengths)) == 1:
        return f"({len(value)}, {lengths[0]})"
    return f"{len(value)} rows of lengths {lengths[:10]}{'...' if len(lengths) > 10 else ''}"
