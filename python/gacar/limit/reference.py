"""A reference minimum-time drive of a road under the car model's own limits:
:func:`reference_drive` (CasADi and IPOPT, ``pip install "gacar[optimal]"``).

The method is TUM's minimum-time trajectory (``opt_mintime_traj`` of
global_racetrajectory_optimization) cut down to gacar's car: a point-mass bicycle in
curvilinear coordinates along the road's centre line (:mod:`gacar.limit.road_frame`),
station ``s`` the independent variable.

**States** at each station (every ``step`` m from the start to the finish line): lateral
offset ``n``, heading error ``xi``, speed ``v``. **Controls** on each interval: the
commanded acceleration ``a`` (throttle times ``engine_accel``, or brake times
``brake_accel``) and the path curvature ``k`` (yaw rate over speed). **Dynamics**
(``kr`` the centre line's curvature, ``sigma`` the car's distance along its path)::

    dsigma/ds = (1 - n kr) / cos xi        dn/ds = (1 - n kr) tan xi
    dxi/ds    = k dsigma/ds - kr           d(v²)/ds = 2 (a - drag(v) - rolling) dsigma/ds

with the core's drag ``engine_accel v² / top_speed²``, integrated by the trapezoidal
rule, and each interval's time ``2 dsigma / (v_i + v_i+1)`` (exact for a constant
acceleration, and finite from rest). **Limits**: ``-brake_accel <= a <= engine_accel``;
``|k| <= tan(max_steer_angle) / wheelbase``; ``|k| v² <= lateral_grip`` at both ends of an
interval; every corner of the car's box at least :data:`RAIL_MARGIN` m inside the rails
the core has (turn rails cut into chords, the road's bend under the box's length
included, the narrowest rail within half a car length); the start pose at rest; the end
on the finish line (the last checkpoint). The time is the sum of the intervals'.

:func:`convergence` checks the discretisation: the relative change of the time when the
step is halved. Solutions are cached per road, car, step and chords (:func:`reference_drive`).
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from gacar._core import CarConfig
from gacar.checks import is_finite
from gacar.errors import GacarError, install_hint
from gacar.limit.inputs import checked_car, checked_terrain
from gacar.limit.road_frame import RoadFrame, Section
from gacar.terrain import Terrain

#: Station spacing of the reference (m): halving it changes a default road's time by
#: well under 0.2 % (RESULTS.md, "The limit of a road").
DEFAULT_STEP = 2.0
#: How far inside the rails the reference keeps the car's corners (m): room for the
#: planner's tracking error.
RAIL_MARGIN = 0.15
#: Slowest speed after the start (m/s), keeping each interval's time finite.
MIN_SPEED = 0.1
#: Largest heading error (rad, about 70°): the car never drives across the road.
MAX_HEADING_ERROR = 1.2
#: The line that names the extra when CasADi is missing.
INSTALL_HINT = f"the reference drive needs CasADi: {install_hint('optimal')}"
#: References kept in memory (a 100-road ``gacar test`` and its planner hit each once).
CACHE_SIZE = 256


@dataclass(frozen=True, eq=False)
class Reference:
    """A minimum-time drive: at each station ``s (N + 1,)``, the car's ``points (N + 1,
    2)``, ``heading``, ``speed`` (m/s) and ``time`` (s from the start); on each interval,
    the commanded ``accel`` (m/s², ``(N,)``) and the path ``curvature`` (1/m, + left);
    ``offset`` and ``heading_error`` in the road's frame; ``step`` (m) the spacing."""

    step: float
    s: np.ndarray
    offset: np.ndarray
    heading_error: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    curvature: np.ndarray
    points: np.ndarray
    heading: np.ndarray
    time: np.ndarray

    @property
    def total_time(self) -> float:
        """The time from the start to the finish line (s)."""
        return float(self.time[-1])

    @property
    def distance(self) -> np.ndarray:
        """The car's distance along its path at each station (m)."""
        moves = np.linalg.norm(np.diff(self.points, axis=0), axis=1)
        return np.concatenate([[0.0], np.cumsum(moves)])


def check_casadi() -> Any:
    """The ``casadi`` module, or a :class:`GacarError` of :data:`INSTALL_HINT`."""
    try:
        import casadi
    except ImportError:
        raise GacarError(INSTALL_HINT) from None
    return casadi


def reference_drive(
    terrain: Terrain,
    car: CarConfig | None = None,
    step: float = DEFAULT_STEP,
    arc_segments: int = 8,
) -> Reference:
    """The minimum-time drive of ``terrain`` (driven as ``terrain.track(arc_segments)``)
    by ``car`` (default ``CarConfig()``), stations ``step`` m apart (see the module
    docstring). Cached: the same road (tiles, sizes, seed and search settings), car,
    step and chords give back the same :class:`Reference`."""
    car = checked_car(car)
    checked_terrain(terrain)
    if not (is_finite(step) and 0.05 <= step <= 10):
        raise ValueError(f"step must be a number of metres from 0.05 to 10, got {step!r}")
    return _cached(terrain, tuple(car.to_dict().items()), float(step), arc_segments)


def convergence(
    terrain: Terrain, car: CarConfig | None = None, step: float = DEFAULT_STEP
) -> float:
    """The relative change of the reference's time when ``step`` is halved."""
    coarse = reference_drive(terrain, car, step).total_time
    fine = reference_drive(terrain, car, step / 2).total_time
    return abs(coarse - fine) / fine


@functools.lru_cache(maxsize=CACHE_SIZE)
def _cached(
    terrain: Terrain, car: tuple[tuple[str, float], ...], step: float, arc_segments: int
) -> Reference:
    return solve(RoadFrame(terrain, arc_segments), CarConfig(**dict(car)), step)


def solve(frame: RoadFrame, car: CarConfig, step: float) -> Reference:
    """The minimum-time drive of ``frame``'s road, uncached."""
    ca = check_casadi()
    geometry = frame.geometry
    start = np.array(geometry.start, dtype=float)
    finish = geometry.checkpoints[-1]
    s0, n0 = frame.locate(start[:2], 0)
    s_end, _ = frame.locate((finish[:2] + finish[2:]) / 2, len(frame.terrain.tiles) - 1)
    stations = _stations(frame, s0, s_end, step)
    intervals = len(stations) - 1
    road = frame.section(stations)
    xi0 = float(np.angle(np.exp(1j * (start[2] - road.heading[0]))))
    middle = frame.section((stations[:-1] + stations[1:]) / 2).curvature
    left, right = _corner_room(stations, road, car)

    states = ca.MX.sym("states", 3, intervals + 1)  # n, xi, v at each station
    controls = ca.MX.sym("controls", 2, intervals)  # a, k on each interval
    interval = _interval_function(ca, car).map(intervals)
    road_rows = ca.DM(np.stack([middle, np.diff(stations)]))
    defects, time, turn = ca.vertsplit(
        interval(states[:, :-1], states[:, 1:], controls, road_rows), [0, 3, 4, 6]
    )
    corners = _corner_function(ca, car).map(intervals + 1)(states) - ca.DM(
        np.stack([left, left, right, right])
    )
    constraints = [ca.vec(defects), ca.vec(turn), ca.vec(corners)]
    grip = np.full(2 * intervals, car.lateral_grip)
    corner_count = 4 * (intervals + 1)
    lbg = np.concatenate([np.zeros(3 * intervals), -grip, np.full(corner_count, -np.inf)])
    ubg = np.concatenate([np.zeros(3 * intervals), grip, np.zeros(corner_count)])

    lower, upper = _variable_bounds(intervals, car, n0, xi0)
    guess = _initial_guess(stations, middle, car, frame.radius)
    x = ca.vertcat(ca.vec(states), ca.vec(controls))
    nlp = {"x": x, "f": ca.sum2(time), "g": ca.vertcat(*constraints)}
    options = {
        "print_time": False,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.tol": 1e-6,
        "ipopt.max_iter": 3000,
    }
    solver = ca.nlpsol("reference", "ipopt", nlp, options)
    result = solver(x0=_packed(guess), lbx=_packed(lower), ubx=_packed(upper), lbg=lbg, ubg=ubg)
    if not solver.stats()["success"]:
        raise GacarError(
            f"IPOPT found no minimum-time drive of the road (terrain seed "
            f"{frame.terrain.stats.seed}): {solver.stats()['return_status']}"
        )
    values = np.asarray(result["x"]).ravel()
    n_opt, xi_opt, v_opt = values[: 3 * (intervals + 1)].reshape(-1, 3).T
    a_opt, k_opt = values[3 * (intervals + 1) :].reshape(-1, 2).T
    times = np.asarray(ca.Function("t", [x], [time])(values)).ravel()
    return Reference(
        step=step,
        s=stations,
        offset=n_opt,
        heading_error=xi_opt,
        speed=v_opt,
        accel=a_opt,
        curvature=k_opt,
        points=road.points + road.normals * n_opt[:, None],
        heading=road.heading + xi_opt,
        time=np.concatenate([[0.0], np.cumsum(times)]),
    )


def _stations(frame: RoadFrame, start: float, end: float, step: float) -> np.ndarray:
    """Stations from ``start`` to ``end`` at most ``step`` apart, every tile edge among
    them: no interval straddles a change of the centre line's curvature."""
    edges = frame.tile_starts[(frame.tile_starts > start) & (frame.tile_starts < end)]
    ends = np.concatenate([[start], edges, [end]])
    pieces = [
        np.linspace(a, b, max(1, math.ceil((b - a) / step)) + 1)[:-1]
        for a, b in itertools.pairwise(ends)
    ]
    return np.concatenate([*pieces, [end]])


def _variable_bounds(
    intervals: int, car: CarConfig, n0: float, xi0: float
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """The lower and upper bounds of each variable by name: the start pose at rest,
    speeds from :data:`MIN_SPEED`, heading errors within :data:`MAX_HEADING_ERROR`, the
    engine and brake, the steering's curvature."""
    steer = math.tan(car.max_steer_angle) / car.wheelbase
    nodes, edges = intervals + 1, intervals
    lower = {
        "n": np.full(nodes, -np.inf),
        "xi": np.full(nodes, -MAX_HEADING_ERROR),
        "v": np.full(nodes, MIN_SPEED),
        "a": np.full(edges, -car.brake_accel),
        "k": np.full(edges, -steer),
    }
    upper = {
        "n": np.full(nodes, np.inf),
        "xi": np.full(nodes, MAX_HEADING_ERROR),
        "v": np.full(nodes, np.inf),
        "a": np.full(edges, car.engine_accel),
        "k": np.full(edges, steer),
    }
    for bounds in (lower, upper):
        bounds["n"][0], bounds["xi"][0], bounds["v"][0] = n0, xi0, 0.0
    return lower, upper


def _initial_guess(
    stations: np.ndarray, curvature: np.ndarray, car: CarConfig, radius: float
) -> dict[str, np.ndarray]:
    """Where IPOPT starts: the centre line, at the speed of a gentle start up to a
    speed the turns allow, steering along the centre line."""
    speed = np.minimum(
        np.sqrt(2 * 0.6 * car.engine_accel * (stations - stations[0])),
        0.8 * math.sqrt(car.lateral_grip * radius),
    )
    return {
        "n": np.zeros(len(stations)),
        "xi": np.zeros(len(stations)),
        "v": np.maximum(speed, MIN_SPEED),
        "a": np.zeros(len(stations) - 1),
        "k": curvature,
    }


def _interval_function(ca: Any, car: CarConfig) -> Any:
    """One interval's trapezoidal defects of n, xi and v², its time and its two
    centripetal accelerations ``k v²``, from the states at both ends, the controls and
    the road: the centre line's curvature ``kr`` and the interval's length ``h``."""
    start, end = ca.SX.sym("start", 3), ca.SX.sym("end", 3)
    control, road = ca.SX.sym("control", 2), ca.SX.sym("road", 2)
    accel, curvature = control[0], control[1]
    kr, h = road[0], road[1]
    drag = car.engine_accel / car.top_speed**2

    def rates(state: Any) -> tuple[Any, Any, Any, Any]:
        n, xi, v = state[0], state[1], state[2]
        dsigma = (1 - n * kr) / ca.cos(xi)
        return (
            dsigma,
            (1 - n * kr) * ca.tan(xi),
            curvature * dsigma - kr,
            2 * (accel - drag * v**2 - car.rolling_resistance) * dsigma,
        )

    r0, r1 = rates(start), rates(end)
    defects = ca.vertcat(
        end[0] - start[0] - h / 2 * (r0[1] + r1[1]),
        end[1] - start[1] - h / 2 * (r0[2] + r1[2]),
        end[2] ** 2 - start[2] ** 2 - h / 2 * (r0[3] + r1[3]),
    )
    time = h * (r0[0] + r1[0]) / (start[2] + end[2])
    turn = ca.vertcat(curvature * start[2] ** 2, curvature * end[2] ** 2)
    return ca.Function("interval", [start, end, control, road], [ca.vertcat(defects, time, turn)])


def _corner_function(ca: Any, car: CarConfig) -> Any:
    """The lateral offsets of the box's corners at one station: front and rear on the
    left, then front and rear on the right (a right offset counted positive)."""
    state = ca.SX.sym("state", 3)
    n, xi = state[0], state[1]
    side, along = car.width / 2 * ca.cos(xi), car.length / 2 * ca.sin(xi)
    corners = ca.vertcat(n + side + along, n + side - along, -n + side + along, -n + side - along)
    return ca.Function("corners", [state], [corners])


def _packed(values: dict[str, np.ndarray]) -> np.ndarray:
    """Per-name arrays of n, xi, v (stations) and a, k (intervals) in the solver's
    order: the states station by station, then the controls interval by interval."""
    states = np.stack([values["n"], values["xi"], values["v"]], axis=1).ravel()
    return np.concatenate([states, np.stack([values["a"], values["k"]], axis=1).ravel()])


def _corner_room(
    stations: np.ndarray, road: Section, car: CarConfig
) -> tuple[np.ndarray, np.ndarray]:
    """The most lateral offset a corner of the car's box may take at each station, on
    the left and on the right: the narrowest rail distance within half a car length
    and a station, less the road's bend under that half length (a bend pushes the
    corners outwards) and :data:`RAIL_MARGIN`."""
    half = car.length / 2
    reach = half + float(np.diff(stations).max())
    low = np.searchsorted(stations, stations - reach, side="left")
    high = np.searchsorted(stations, stations + reach, side="right")
    bend = half**2 / 2
    room_left, room_right = np.empty(len(stations)), np.empty(len(stations))
    for i, (a, b) in enumerate(zip(low, high, strict=True)):
        curvature = road.curvature[a:b]
        room_left[i] = road.left[a:b].min() - bend * max(-curvature.min(), 0.0)
        room_right[i] = road.right[a:b].min() - bend * max(curvature.max(), 0.0)
    return room_left - RAIL_MARGIN, room_right - RAIL_MARGIN
