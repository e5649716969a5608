"""Networks to and from self-describing JSON files.

A network file holds ``format`` (``"gacar-network"``), ``version``, the layer sizes, the
activation, every layer's weights (row-major, out x in) and biases as lists of numbers,
and ``meta`` (where it came from: run, generation, fitness). Each float32 is written as
the float64 of the same value, which JSON round-trips exactly, so a network loads back
bit for bit.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from itertools import pairwise
from pathlib import Path
from typing import Any

import numpy as np

from gacar._core import genome_size
from gacar.checks import is_whole
from gacar.documents import check_format
from gacar.errors import GacarError

FORMAT = "gacar-network"
VERSION = 1
#: Largest file accepted: a network is a few kilobytes; this guards memory.
MAX_BYTES = 64 * 1024 * 1024


class NetworkFileError(GacarError):
    """A network file that is not ours, of a newer version, or inconsistent."""


@dataclass(frozen=True)
class Network:
    """A loaded network: its genome (float32), layer sizes, activation and metadata."""

    genome: np.ndarray
    layers: tuple[int, ...]
    activation: str = "tanh"
    meta: dict[str, Any] = field(default_factory=dict)


def save_network(
    path: str | Path, genome: np.ndarray, layers: tuple[int, ...], meta: dict | None = None
) -> None:
    """Writes ``genome`` (laid out as :mod:`gacar.simulator` describes) as JSON."""
    genome = np.asarray(genome)
    if genome.dtype != np.float32 or genome.shape != (genome_size(layers),):
        raise ValueError(
            f"genome must be float32 of shape ({genome_size(layers)},) for layers "
            f"{tuple(layers)}, got {genome.dtype} {genome.shape}"
        )
    if not np.all(np.isfinite(genome)):
        raise ValueError("genome must be finite")
    weights, biases = [], []
    offset = 0
    for n_in, n_out in pairwise(layers):
        w = genome[offset : offset + n_in * n_out].reshape(n_out, n_in)
        offset += n_in * n_out
        b = genome[offset : offset + n_out]
        offset += n_out
        weights.append(w.astype(np.float64).tolist())
        biases.append(b.astype(np.float64).tolist())
    document = {
        "format": FORMAT,
        "version": VERSION,
        "layers": [int(n) for n in layers],
        "activation": "tanh",
        "weights": weights,
        "biases": biases,
        "meta": meta or {},
    }
    Path(path).write_text(json.dumps(document, indent=1) + "\n", encoding="utf-8")


def load_network(path: str | Path) -> Network:
    """Reads a network file; anything malformed raises :class:`NetworkFileError`."""
    path = Path(path)
    if not path.is_file():
        raise NetworkFileError(f"{path}: no such network file")
    if path.stat().st_size > MAX_BYTES:
        raise NetworkFileError(f"{path}: larger than {MAX_BYTES} bytes, not a network file")
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise NetworkFileError(f"{path}: not a gacar network file (not JSON: {exc})") from None
    return network_from_dict(document, str(path))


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
    layers = document.get("layers")
    if (
        not isinstance(layers, list)
        or len(layers) < 2
        or not all(is_whole(n) and 1 <= n <= 100_000 for n in layers)
    ):
        raise NetworkFileError(f"{where}: layers must be two or more sizes, got {layers!r}")
    if document.get("activation") != "tanh":
        raise NetworkFileError(f"{where}: activation {document.get('activation')!r} unsupported")
    weights, biases = document.get("weights"), document.get("biases")
    pairs = list(pairwise(layers))
    if not isinstance(weights, list) or not isinstance(biases, list):
        raise NetworkFileError(f"{where}: weights and biases must be lists")
    if len(weights) != len(pairs) or len(biases) != len(pairs):
        raise NetworkFileError(f"{where}: {len(pairs)} layers of weights expected")
    parts = []
    for k, ((n_in, n_out), w, b) in enumerate(zip(pairs, weights, biases, strict=True)):
        w_arr = _numbers(w, (n_out, n_in), f"{where}: weights of layer {k + 1}")
        b_arr = _numbers(b, (n_out,), f"{where}: biases of layer {k + 1}")
        parts += [w_arr.reshape(-1), b_arr]
    meta = document.get("meta", {})
    if not isinstance(meta, dict):
        raise NetworkFileError(f"{where}: meta must be a mapping")
    return Network(np.concatenate(parts), tuple(layers), "tanh", meta)


def _numbers(value: Any, shape: tuple[int, ...], what: str) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise NetworkFileError(f"{what} must be numbers of shape {shape}") from None
    if array.shape != shape:
        raise NetworkFileError(f"{what} must have shape {shape}, got {array.shape}")
    if not np.all(np.abs(array) <= np.finfo(np.float32).max):
        raise NetworkFileError(f"{what} must be finite float32 values")
    return array.astype(np.float32)
