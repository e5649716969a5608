"""A self-contained HTML replay viewer of one generation (the paper's replay system, Fig. 6).

:func:`write_viewer` writes one HTML file that needs nothing else: no network, no libraries,
the data inlined as JSON in a ``<script type="application/json">`` tag and drawn by vanilla
JavaScript on canvases (the page is the package resource ``gacar/viewer.html``). It shows
the terrain from above (fit to the window; drag to pan, wheel to zoom), every car moving
with play / pause, speed and a time slider (playing from the moment the page opens), the
sensor rays and the network of the selected car (click a car or a table row; at first the
fittest car whose network the page holds, else the fittest), a sortable table of the
cars' results and the run's fitness chart with this generation marked (hidden for a page
of no run: a test's drive, a terrain). :func:`viewer_iframe` puts the page inline in a
notebook.

Data (``data`` argument; lists may be numpy arrays, numbers numpy scalars)::

    {
      "title": str,
      "generation": int,                  # >= 0
      "dt": float,                        # seconds per simulation step, > 0
      "pose_every": int,                  # poses are recorded every this many steps, >= 1
      "terrain": {
        "bounds": [xmin, ymin, xmax, ymax],          # metres
        "roads": [[[x, y], ...], ...],               # road surface polygons, >= 3 points each
        "rails": [[x1, y1, x2, y2], ...],
        "checkpoints": [[x1, y1, x2, y2], ...],      # at least one, in driving order
        "scores": [float, ...],                      # one per checkpoint
        "start": [x, y, heading],
        "finish": int | None,                        # index into checkpoints
        "rules": {                                   # optional: a road with rules
          "limit_signs": [[x1, y1, x2, y2, kmh | None], ...],   # None: no limit
          "stop_lines": [[x1, y1, x2, y2, kind, a, b, c, d], ...],  # as gacar.Rules has them
          "pedestrians": [[x1, y1, x2, y2, speed, wait, offset, radius], ...],
        },
        "reference": {                               # optional: a reference drive
          "points": [[x, y], ...],                   # at least 2, in driving order
          "heading": [float, ...],                   # radians, one a point
          "speed": [float, ...],                     # m/s >= 0, one a point
          "time": [float, ...],                      # s from the start, non-decreasing
        },
      },
      "sensor_angles": [float, ...],      # radians from the heading, counter-clockwise positive
      "sensor_range": float,              # metres, > 0
      "car_size": [length, width],        # metres, > 0
      "cars": [                           # at least one
        {
          "poses": [[x, y, heading], ...],  # heading radians counter-clockwise from +x
          "rays": [[d1, ..., dn], ...],     # ray lengths (m) at each pose, n sensor angles
          "fitness": float,
          "checkpoint_score": float,
          "crashed": bool,
          "finished": bool,
          "finish_time": float | None,      # seconds
          "alive_time": float,              # seconds = steps * dt
          "infractions": {                  # optional: on a road with rules
            "red_lights": int, "stop_signs": int, "pedestrians_hit": int,
            "speeding_time": float,
          },
          "name": str,                      # optional: the driver ("network", a baseline)
          "sensor_angles": [float, ...],    # optional: this car's own rays, where they
          "sensor_range": float,            #   differ from the page's (a baseline beside
                                            #   a network of other rays); else the page's
          "network": {                      # optional: the car's network drawn
            "nodes": [{"label": str, "kind": "input" | "hidden" | "output",
                       "layer": int}, ...],          # by slot; layer: the column, >= 0
            "links": [[source, target, weight], ...],  # node indices, source's layer lower
            "activations": [[v1, ..., vn], ...],     # every node's value at each pose
          },
        },
        ...
      ],
      "chart": {"generations": [int, ...], "max_fitness": [float, ...],
                "mean_fitness": [float, ...]},   # equal lengths, may be empty
    }

A car that ran ``steps = round(alive_time / dt)`` steps has ``1 + ceil(steps / pose_every)``
poses: pose ``j`` is at time ``min(j * pose_every, steps) * dt``, the first is the start and
the last is where the car stopped (crash, finish or time-out); the viewer keeps drawing it
there, faded. Poses and rays are stored to the millimetre, headings to 1e-4 rad.

A car's rays are the page's ``sensor_angles`` and ``sensor_range`` unless it carries its
own (written only where they differ, so that a page of cars that all sense alike holds
them once): its ``rays`` rows have one length per angle of its own.

A car's ``network`` (:func:`gacar.network_drawing.drawn_networks`) is drawn beside the
map while the car is selected: nodes in columns by layer, links coloured by the weight's
sign and as thick as its size, each node filled by its value at the slider's time (the
nearest pose's, as the rays); weights and values are stored to 1e-4. A page holds it for a
few cars only (each pose carries a value per node).

A terrain's ``reference`` (:func:`reference_data` of a :class:`gacar.limit.Reference`,
``gacar replay --reference``) is drawn as a line coloured by its speed, with a dashed
box where the reference drive is at the slider's time.
"""

from __future__ import annotations

import html
import json
import math
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from gacar.outputs import HTML, refuse_gacar_data
from gacar.rules import REPORTED_INFRACTIONS

if TYPE_CHECKING:
    from gacar.limit.reference import Reference

#: Where the template ``viewer.html`` takes the JSON data.
PLACEHOLDER = "__GACAR_REPLAY_DATA__"

_TOP_KEYS = (
    "title",
    "generation",
    "dt",
    "pose_every",
    "terrain",
    "sensor_angles",
    "sensor_range",
    "car_size",
    "cars",
    "chart",
)
_TERRAIN_KEYS = ("bounds", "roads", "rails", "checkpoints", "scores", "start", "finish")
_CAR_KEYS = (
    "poses",
    "rays",
    "fitness",
    "checkpoint_score",
    "crashed",
    "finished",
    "finish_time",
    "alive_time",
)
_CAR_OPTIONAL = ("infractions", "name", "network", "sensor_angles", "sensor_range")
_CHART_KEYS = ("generations", "max_fitness", "mean_fitness")
_RULE_KEYS = ("limit_signs", "stop_lines", "pedestrians")
_REFERENCE_KEYS = ("points", "heading", "speed", "time")
_INFRACTION_KEYS = REPORTED_INFRACTIONS
_NETWORK_KEYS = ("nodes", "links", "activations")
_NODE_KEYS = ("label", "kind", "layer")
#: The kinds of a drawn network's nodes.
NODE_KINDS = ("input", "hidden", "output")
# JSON escapes for the characters that could end or confuse the <script> element holding it;
# they occur in JSON text only inside strings, where the escapes mean the same.
_SCRIPT_ESCAPES = {"<": "\\u003c", ">": "\\u003e", "&": "\\u0026"}


def render_viewer(data: Mapping[str, Any]) -> str:
    """The viewer page of ``data`` (see the module docstring) as HTML text.

    Raises ValueError, naming the offending field, where ``data`` does not fit the schema.
    """
    text = json.dumps(validate_viewer_data(data), separators=(",", ":"), allow_nan=False)
    for char, escape in _SCRIPT_ESCAPES.items():
        text = text.replace(char, escape)
    template = resources.files("gacar").joinpath("viewer.html").read_text(encoding="utf-8")
    return template.replace(PLACEHOLDER, text)


def viewer_iframe(data: Mapping[str, Any], height: int = 640) -> str:
    """The viewer page of ``data`` inline: an ``<iframe>`` whose ``srcdoc`` is the page
    (html-escaped), sandboxed to run its scripts only, ``height`` pixels high. What a
    notebook shows for a run, a replay, a test report or a terrain (``_repr_html_``): no
    server, no file."""
    page = html.escape(render_viewer(data), quote=True)
    return (
        f'<iframe srcdoc="{page}" sandbox="allow-scripts" title="gacar viewer" '
        f'style="width: 100%; height: {int(height)}px; border: 0"></iframe>'
    )


def write_viewer(path: str | Path, data: Mapping[str, Any]) -> None:
    """Write the viewer page of ``data`` to ``path`` (UTF-8); see :func:`render_viewer`.
    A ``path`` that is a run file, a network file or a file another gacar is writing
    (through symlinks too) is refused with :class:`gacar.outputs.OutputRefused`."""
    refuse_gacar_data(path, HTML)
    Path(path).write_text(render_viewer(data), encoding="utf-8")


def validate_viewer_data(data: Mapping[str, Any]) -> dict[str, Any]:
    """A checked, JSON-ready copy of ``data``: plain lists, floats and ints, poses and rays
    rounded. Raises ValueError, naming the field, where ``data`` does not fit the schema."""
    _keys(data, _TOP_KEYS, "data")
    if not isinstance(data["title"], str):
        raise ValueError(f"title: expected a string, got {type(data['title']).__name__}")
    dt = _positive(data["dt"], "dt")
    pose_every = _integer(data["pose_every"], "pose_every", minimum=1)
    angles = _angles(data["sensor_angles"], "sensor_angles")
    cars = _sequence(data["cars"], "cars")
    if not cars:
        raise ValueError("cars: expected at least one car")
    return {
        "title": data["title"],
        "generation": _integer(data["generation"], "generation", minimum=0),
        "dt": dt,
        "pose_every": pose_every,
        "terrain": _terrain(data["terrain"]),
        "sensor_angles": angles,
        "sensor_range": _positive(data["sensor_range"], "sensor_range"),
        "car_size": [
            _positive(v, f"car_size[{i}]")
            for i, v in enumerate(_numbers(data["car_size"], "car_size", length=2))
        ],
        "cars": [
            _car(car, f"cars[{k}]", dt, pose_every, len(angles)) for k, car in enumerate(cars)
        ],
        "chart": _chart(data["chart"]),
    }


def _terrain(terrain: Any) -> dict[str, Any]:
    _keys(terrain, _TERRAIN_KEYS, "terrain", optional=("rules", "reference"))
    xmin, ymin, xmax, ymax = _numbers(terrain["bounds"], "terrain.bounds", length=4)
    if not (xmin < xmax and ymin < ymax):
        raise ValueError(
            f"terrain.bounds: expected xmin < xmax and ymin < ymax, got {[xmin, ymin, xmax, ymax]}"
        )
    roads = []
    for i, polygon in enumerate(_sequence(terrain["roads"], "terrain.roads")):
        points = _rows(polygon, f"terrain.roads[{i}]", 2).tolist()
        if len(points) < 3:
            raise ValueError(f"terrain.roads[{i}]: expected at least 3 points, got {len(points)}")
        roads.append(points)
    checkpoints = _rows(terrain["checkpoints"], "terrain.checkpoints", 4).tolist()
    if not checkpoints:
        raise ValueError("terrain.checkpoints: expected at least one checkpoint")
    scores = _numbers(terrain["scores"], "terrain.scores", length=len(checkpoints))
    finish = terrain["finish"]
    if finish is not None:
        finish = _integer(finish, "terrain.finish", minimum=0)
        if finish >= len(checkpoints):
            raise ValueError(f"terrain.finish: {finish} >= {len(checkpoints)} checkpoints")
    checked = {
        "bounds": [xmin, ymin, xmax, ymax],
        "roads": roads,
        "rails": _rows(terrain["rails"], "terrain.rails", 4).tolist(),
        "checkpoints": checkpoints,
        "scores": scores,
        "start": _numbers(terrain["start"], "terrain.start", length=3),
        "finish": finish,
    }
    if "rules" in terrain:
        checked["rules"] = _rules(terrain["rules"])
    if "reference" in terrain:
        checked["reference"] = _reference(terrain["reference"])
    return checked


def reference_data(reference: Reference) -> dict[str, Any]:
    """A terrain's ``reference`` entry (see the module docstring) for ``reference``."""
    return {
        "points": reference.points.round(3).tolist(),
        "heading": reference.heading.round(4).tolist(),
        "speed": reference.speed.round(3).tolist(),
        "time": reference.time.round(4).tolist(),
    }


def _reference(reference: Any) -> dict[str, Any]:
    where = "terrain.reference"
    _keys(reference, _REFERENCE_KEYS, where)
    points = _rows(reference["points"], f"{where}.points", 2)
    if len(points) < 2:
        raise ValueError(f"{where}.points: expected at least 2 points, got {len(points)}")
    columns = {
        key: _numbers(reference[key], f"{where}.{key}", length=len(points))
        for key in ("heading", "speed", "time")
    }
    if min(columns["speed"]) < 0:
        raise ValueError(f"{where}.speed: expected speeds >= 0")
    if np.any(np.diff(columns["time"]) < 0):
        raise ValueError(f"{where}.time: expected times that never decrease")
    return {"points": points.tolist(), **columns}


def _rules(rules: Any) -> dict[str, Any]:
    _keys(rules, _RULE_KEYS, "terrain.rules")
    signs = []
    for i, sign in enumerate(_sequence(rules["limit_signs"], "terrain.rules.limit_signs")):
        where = f"terrain.rules.limit_signs[{i}]"
        items = _sequence(sign, where)
        if len(items) != 5:
            raise ValueError(f"{where}: expected x1, y1, x2, y2, km/h or None")
        limit = None if items[4] is None else _positive(items[4], f"{where}[4]")
        signs.append([*_numbers(items[:4], where), limit])
    return {
        "limit_signs": signs,
        "stop_lines": _rows(rules["stop_lines"], "terrain.rules.stop_lines", 9).tolist(),
        "pedestrians": _rows(rules["pedestrians"], "terrain.rules.pedestrians", 8).tolist(),
    }


def _angles(value: Any, where: str) -> list[float]:
    """Ray angles: at least one finite number."""
    angles = _numbers(value, where)
    if not angles:
        raise ValueError(f"{where}: expected at least one angle")
    return angles


def _car(car: Any, where: str, dt: float, pose_every: int, sensors: int) -> dict[str, Any]:
    """A car checked; its ``rays`` have ``sensors`` lengths a row unless it carries
    ``sensor_angles`` of its own."""
    _keys(car, _CAR_KEYS, where, optional=_CAR_OPTIONAL)
    own: dict[str, Any] = {}
    if "sensor_angles" in car:
        own["sensor_angles"] = _angles(car["sensor_angles"], f"{where}.sensor_angles")
        sensors = len(own["sensor_angles"])
    if "sensor_range" in car:
        own["sensor_range"] = _positive(car["sensor_range"], f"{where}.sensor_range")
    alive_time = _number(car["alive_time"], f"{where}.alive_time")
    if alive_time < 0:
        raise ValueError(f"{where}.alive_time: expected >= 0, got {alive_time}")
    poses = _rows(car["poses"], f"{where}.poses", 3)
    poses[:, :2] = np.round(poses[:, :2], 3)
    poses[:, 2] = np.round(poses[:, 2], 4)
    expected = 1 + math.ceil(round(alive_time / dt) / pose_every)
    if len(poses) != expected:
        raise ValueError(
            f"{where}.poses: expected {expected} poses (alive_time {alive_time} s, dt {dt} s, "
            f"pose_every {pose_every}), got {len(poses)}"
        )
    rays = np.round(_rows(car["rays"], f"{where}.rays", sensors), 3)
    if len(rays) != len(poses):
        raise ValueError(f"{where}.rays: expected {len(poses)} rows (one a pose), got {len(rays)}")
    if (rays < 0).any():
        raise ValueError(f"{where}.rays: ray lengths must be >= 0")
    finish_time = car["finish_time"]
    checked = {
        "poses": poses.tolist(),
        "rays": rays.tolist(),
        "fitness": _number(car["fitness"], f"{where}.fitness"),
        "checkpoint_score": _number(car["checkpoint_score"], f"{where}.checkpoint_score"),
        "crashed": _boolean(car["crashed"], f"{where}.crashed"),
        "finished": _boolean(car["finished"], f"{where}.finished"),
        "finish_time": None
        if finish_time is None
        else _number(finish_time, f"{where}.finish_time"),
        "alive_time": alive_time,
    }
    if "infractions" in car:
        found = car["infractions"]
        _keys(found, _INFRACTION_KEYS, f"{where}.infractions")
        counts = {
            name: _integer(found[name], f"{where}.infractions.{name}", minimum=0)
            for name in _INFRACTION_KEYS[:3]
        }
        speeding = _number(found["speeding_time"], f"{where}.infractions.speeding_time")
        checked["infractions"] = {**counts, "speeding_time": speeding}
    if "name" in car:
        if not isinstance(car["name"], str):
            raise ValueError(f"{where}.name: expected a string, got {type(car['name']).__name__}")
        checked["name"] = car["name"]
    if "network" in car:
        checked["network"] = _network(car["network"], f"{where}.network", len(poses))
    return {**checked, **own}


def _network(network: Any, where: str, poses: int) -> dict[str, Any]:
    """A car's drawn network: nodes, links between them from a lower layer to a higher
    one, and every node's value at each of the car's ``poses``."""
    _keys(network, _NETWORK_KEYS, where)
    nodes = []
    for i, node in enumerate(_sequence(network["nodes"], f"{where}.nodes")):
        at = f"{where}.nodes[{i}]"
        _keys(node, _NODE_KEYS, at)
        if not isinstance(node["label"], str):
            raise ValueError(f"{at}.label: expected a string, got {type(node['label']).__name__}")
        if node["kind"] not in NODE_KINDS:
            raise ValueError(f"{at}.kind: expected one of {list(NODE_KINDS)}, got {node['kind']!r}")
        layer = _integer(node["layer"], f"{at}.layer", minimum=0)
        nodes.append({"label": node["label"], "kind": node["kind"], "layer": layer})
    if not nodes:
        raise ValueError(f"{where}.nodes: expected at least one node")
    links = []
    for i, (source, target, weight) in enumerate(_rows(network["links"], f"{where}.links", 3)):
        ends = (source, target)
        if any(end != int(end) or not 0 <= end < len(nodes) for end in ends):
            raise ValueError(
                f"{where}.links[{i}]: expected node indices 0 to {len(nodes) - 1}, got {ends}"
            )
        if nodes[int(source)]["layer"] >= nodes[int(target)]["layer"]:
            raise ValueError(f"{where}.links[{i}]: a link must go to a node of a higher layer")
        links.append([int(source), int(target), round(float(weight), 4)])
    activations = _rows(network["activations"], f"{where}.activations", len(nodes))
    if len(activations) != poses:
        raise ValueError(
            f"{where}.activations: expected {poses} rows (one a pose), got {len(activations)}"
        )
    return {"nodes": nodes, "links": links, "activations": activations.round(4).tolist()}


def _chart(chart: Any) -> dict[str, Any]:
    _keys(chart, _CHART_KEYS, "chart")
    generations = [
        _integer(g, f"chart.generations[{i}]", minimum=0)
        for i, g in enumerate(_sequence(chart["generations"], "chart.generations"))
    ]
    return {
        "generations": generations,
        "max_fitness": _numbers(chart["max_fitness"], "chart.max_fitness", len(generations)),
        "mean_fitness": _numbers(chart["mean_fitness"], "chart.mean_fitness", len(generations)),
    }


def _keys(value: Any, keys: Sequence[str], where: str, optional: Sequence[str] = ()) -> None:
    """``value`` must be a mapping with exactly ``keys``, and any of ``optional``."""
    if not isinstance(value, Mapping):
        raise ValueError(f"{where}: expected a mapping, got {type(value).__name__}")
    missing = [key for key in keys if key not in value]
    unknown = [key for key in value if key not in keys and key not in optional]
    if missing or unknown:
        raise ValueError(f"{where}: missing keys {missing}, unknown keys {unknown}")


def _sequence(value: Any, where: str) -> list[Any]:
    if isinstance(value, np.ndarray):
        return list(value)
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise ValueError(f"{where}: expected a list, got {type(value).__name__}")
    return list(value)


def _number(value: Any, where: str) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
        raise ValueError(f"{where}: expected a number, got {type(value).__name__}")
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{where}: expected a finite number, got {number}")
    return number


def _positive(value: Any, where: str) -> float:
    number = _number(value, where)
    if number <= 0:
        raise ValueError(f"{where}: expected a number > 0, got {number}")
    return number


def _integer(value: Any, where: str, minimum: int) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{where}: expected a whole number, got {type(value).__name__}")
    if value < minimum:
        raise ValueError(f"{where}: expected >= {minimum}, got {value}")
    return int(value)


def _boolean(value: Any, where: str) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{where}: expected true or false, got {type(value).__name__}")
    return bool(value)


def _numbers(value: Any, where: str, length: int | None = None) -> list[float]:
    """A list of finite numbers, of ``length`` if given."""
    items = _sequence(value, where)
    if length is not None and len(items) != length:
        raise ValueError(f"{where}: expected {length} numbers, got {len(items)}")
    return [_number(v, f"{where}[{i}]") for i, v in enumerate(items)]


def _rows(value: Any, where: str, width: int) -> np.ndarray:
    """Rows of ``width`` finite numbers each, as an ``(N, width)`` float64 array."""
    try:  # fast path for large, well-formed data: numpy converts it in one go
        array = np.asarray(value)
    except ValueError:  # ragged rows: the checks below name the bad one
        array = None
    if (
        array is not None
        and array.dtype.kind in "iuf"
        and array.shape[1:] == (width,)
        and np.isfinite(array).all()
    ):
        return array.astype(np.float64)
    rows = [_numbers(row, f"{where}[{i}]", width) for i, row in enumerate(_sequence(value, where))]
    return np.array(rows, dtype=np.float64).reshape(len(rows), width)
