"""Time-optimal and minimal-warp timing laws for differential-drive robots with hard
wheel-speed limits, over the Rust library ``diffdrive-refine``.

The robot model is eq. (1) of Zeiaee, Soltani-Zarrin and Langari: wheel speeds
``|u_L|, |u_R| <= Um`` as inputs. A problem (robot, limits, start, controller, path, desired
timing, objective, grid) is what the command-line tool reads from a file (``FORMAT.md``);
here it is built from keyword arguments and numpy arrays, or loaded from such a file, and
gives the same results as the tool::

    import numpy as np
    import diffdrive_refine as ddr

    pts = np.c_[np.linspace(0, 2, 50), 0.3 * np.sin(np.linspace(0, 3, 50))]
    problem = ddr.problem(ddr.Robot.table_i(), ddr.points(pts), wheel_speed=10.0,
                          wheel_accel=40.0, heading=0.0)
    law = problem.refine()                 # time optimal by default
    print(law.duration, law.max_wheel_speed, law.status)
    run = problem.simulate(law)            # the Theorem III follower at 1 kHz
    assert run.arrived and run.min_gamma == 1.0

Objectives: ``time_optimal`` (the fastest law under the wheel speed and acceleration limits
everywhere along the path), ``minimal_warp`` (closest to the desired schedule),
``global_rescale`` (eq. 15), ``online_gamma`` (eq. 18) and ``flying_lap`` (the steady lap of
a closed track). Paths come from points, lines, arcs, a CSV file (:func:`csv`) or a ROS
``nav_msgs/Path`` in YAML (:func:`ros_path`); ``Refined.trajectory()`` samples a law in time
for a wheel controller. Errors are :class:`ProblemError`
(a ``ValueError`` naming the field, ``err.field == "robot.phi"``) and :class:`SolverError`
(a convex solver's status).
"""

from __future__ import annotations

import json as _json
import math as _math
import os as _os
from typing import Any, Dict, Iterable, List, Optional, Sequence, Union

import numpy as _np


class ProblemError(ValueError):
    """A bad problem or argument: ``field`` is its path (``robot.phi``, ``path.points[3]``)
    and ``message`` what was wrong with it."""

    def __init__(self, message: str, field: str):
        super().__init__(f"{field}: {message}")
        self.message = message
        self.field = field


class SolverError(RuntimeError):
    """A convex solver (Clarabel) stopped without a usable solution: ``status`` is its
    status, ``field`` the part of the problem it concerns."""

    def __init__(self, message: str, field: str, status: str):
        super().__init__(f"{field}: {message}")
        self.message = message
        self.field = field
        self.status = status


from ._native import Problem, Refined, Robot, SharedLaw, SimResult  # noqa: E402
from ._native import refine_many, shared_time_optimal  # noqa: E402
from ._native import schema_json as _schema_json  # noqa: E402
from ._native import __version__  # noqa: E402

__all__ = [
    "Problem",
    "ProblemError",
    "Refined",
    "Robot",
    "SharedLaw",
    "SimResult",
    "SolverError",
    "arc",
    "check",
    "composite",
    "csv",
    "from_dict",
    "line",
    "load_problem",
    "points",
    "problem",
    "refine",
    "refine_many",
    "ros_path",
    "schema",
    "shared_time_optimal",
    "simulate",
]

PathSpec = Dict[str, Any]


def _plain(value: Any, field: str) -> Any:
    """``value`` as JSON holds it: numpy scalars and arrays as Python numbers and lists. A
    number that is not finite is refused by its ``field`` (JSON has no NaN or infinity)."""
    if isinstance(value, dict):
        return {k: _plain(v, f"{field}.{k}" if field else k) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v, f"{field}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, _np.ndarray):
        return _plain(value.tolist(), field)
    if isinstance(value, _np.generic):
        value = value.item()
    if isinstance(value, float) and not _math.isfinite(value):
        raise ProblemError(f"must be finite, got {value}", field)
    return value


def _pair(p: Sequence[float], name: str) -> List[float]:
    a = _np.asarray(p, dtype=float)
    if a.shape != (2,):
        raise ProblemError(f"must be a point [x, y], got shape {a.shape}", name)
    return [float(a[0]), float(a[1])]


def _track(spec: PathSpec, closed: bool, laps: Optional[int]) -> PathSpec:
    if closed:
        spec["closed"] = True
    if laps is not None:
        spec["laps"] = laps
    return spec


def points(xy: Any, *, closed: bool = False, laps: Optional[int] = None) -> PathSpec:
    """A cubic spline through the points ``xy`` (an n x 2 array, n >= 2), parametrised by
    arc length. ``closed``: a closed track through them (a periodic spline back to the first
    point, n >= 3), run ``laps`` times (default 1)."""
    a = _np.asarray(xy, dtype=float)
    if a.ndim != 2 or a.shape[1] != 2:
        raise ProblemError(f"must be an n x 2 array of points, got shape {a.shape}", "path.points")
    return _track({"points": a.tolist()}, closed, laps)


def csv(
    file: Union[str, "_os.PathLike[str]"],
    *,
    columns: Optional[Sequence[str]] = None,
    closed: bool = False,
    laps: Optional[int] = None,
) -> PathSpec:
    """The points of a CSV file: its columns ``x`` and ``y`` (or the two named in
    ``columns``) by the header row, other columns ignored, ``#`` lines comments. ``closed``
    and ``laps`` as for :func:`points`."""
    spec: PathSpec = {"csv": _os.fspath(file)}
    if columns is not None:
        spec["columns"] = [str(c) for c in columns]
    return _track(spec, closed, laps)


def ros_path(
    file: Union[str, "_os.PathLike[str]"], *, closed: bool = False, laps: Optional[int] = None
) -> PathSpec:
    """The points of a ROS ``nav_msgs/Path`` in YAML, as ``ros2 topic echo --once`` prints it;
    its first pose's orientation is the start heading unless ``heading`` is given."""
    return _track({"ros_path": _os.fspath(file)}, closed, laps)


def schema() -> Dict[str, Any]:
    """The problem file's JSON Schema (``diffdrive-refine schema`` prints the same)."""
    return _json.loads(_schema_json())


def line(start: Sequence[float], end: Sequence[float]) -> PathSpec:
    """The segment from ``start`` to ``end``."""
    return {"line": {"start": _pair(start, "path.line.start"), "end": _pair(end, "path.line.end")}}


def arc(centre: Sequence[float], radius: float, start_angle: float, sweep: float) -> PathSpec:
    """The circular arc about ``centre`` from the polar angle ``start_angle`` through
    ``sweep`` (rad; positive counter-clockwise)."""
    return {
        "arc": {
            "centre": _pair(centre, "path.arc.centre"),
            "radius": float(radius),
            "start_angle": float(start_angle),
            "sweep": float(sweep),
        }
    }


def composite(*pieces: PathSpec) -> PathSpec:
    """Pieces joined end to start (each starts where the previous ends, to a micrometre);
    corners where the tangent turns are stops of a law with an acceleration limit."""
    return {"composite": list(pieces)}


def problem(
    robot: Robot,
    path: PathSpec,
    wheel_speed: float,
    *,
    wheel_accel: Optional[float] = None,
    margin: Optional[float] = None,
    heading: Optional[float] = None,
    position: Optional[Sequence[float]] = None,
    eta: Optional[float] = None,
    boundary_layer: Optional[float] = None,
    period: Optional[float] = None,
    speed: Optional[float] = None,
    times: Optional[Any] = None,
    start_speed: Optional[float] = None,
    end_speed: Optional[float] = None,
    free_ends: bool = False,
    objective: str = "time_optimal",
    grid: Optional[int] = None,
    spacing: Optional[str] = None,
    strict: bool = True,
) -> Problem:
    """A problem, as a problem file of the command-line tool gives it (``FORMAT.md``).

    ``wheel_speed`` is Um (rad/s) and ``wheel_accel`` Am (rad/s^2, None: not limited);
    ``margin`` tightens both (default 0.005). The robot starts at ``position`` (default the
    path's first point) with heading ``heading`` (rad; None: the steady heading there, with no
    transient). The Theorem III follower approaches the path at ``eta`` (default 0.3 rad)
    with the sign law, or a boundary layer of ``boundary_layer`` metres, sampled every
    ``period`` seconds (default 1e-3; the law is certified for that sampled loop). The desired
    timing is a constant ``speed`` (m/s) or ``times`` (one per path point, with
    :func:`points`); the objectives that keep or scale a schedule need one, ``time_optimal``
    and ``flying_lap`` do not. ``start_speed`` and ``end_speed`` (m/s) default to rest (to
    as fast as the limits allow with ``free_ends``). ``grid`` segments default to the number of path
    points for :func:`points`, else 1000, spaced ``"graded"`` (the default) or ``"uniform"``
    (``spacing``); ``strict`` re-solves until the dense resampling
    shows no excess over the limits. Values may be numpy scalars and arrays; a value that is
    not finite raises :class:`ProblemError` naming its field.
    """
    limits: Dict[str, Any] = {"wheel_speed": wheel_speed}
    if wheel_accel is not None:
        limits["wheel_accel"] = wheel_accel
    if margin is not None:
        limits["margin"] = margin
    start: Dict[str, Any] = {} if heading is None else {"heading": heading}
    if position is not None:
        start["position"] = _pair(position, "start.position")
    controller: Dict[str, Any] = {}
    if eta is not None:
        controller["eta"] = eta
    if boundary_layer is not None:
        controller["switching"] = {"boundary_layer": boundary_layer}
    if period is not None:
        controller["period"] = period
    timing: Optional[Dict[str, Any]] = None
    if times is not None:
        timing = {"times": _np.asarray(times, dtype=float).tolist()}
    elif speed is not None:
        timing = {"speed": speed}
    file: Dict[str, Any] = {
        "robot": {
            "wheel_radius": robot.wheel_radius,
            "com_distance": robot.com_distance,
            "phi": robot.phi,
        },
        "limits": limits,
        "start": start,
        "controller": controller,
        "path": path,
        "objective": objective,
        "strict": strict,
    }
    if timing is not None:
        file["timing"] = timing
    if start_speed is not None or end_speed is not None or free_ends:
        boundary: Dict[str, Any] = {
            k: v for k, v in (("start_speed", start_speed), ("end_speed", end_speed)) if v is not None
        }
        if free_ends:
            boundary["free"] = True
        file["boundary"] = boundary
    if grid is not None:
        file["grid"] = grid
    if spacing is not None:
        file["spacing"] = spacing
    return from_dict(file)


def from_dict(file: Dict[str, Any], directory: Optional[Union[str, "_os.PathLike[str]"]] = None) -> Problem:
    """The problem of a dict laid out as a problem file (``FORMAT.md``): numpy scalars and
    arrays are taken as the numbers and lists they hold, a number that is not finite is
    refused by its field; files it names are found in ``directory`` (default the current
    one)."""
    if not isinstance(file, dict):
        raise ProblemError(f"must be a dict laid out as a problem file, got {type(file).__name__}", "(file)")
    text = _json.dumps(_plain(file, ""), allow_nan=False)
    return Problem.from_json(text, None if directory is None else _os.fspath(directory))


def load_problem(path: Union[str, "_os.PathLike[str]"]) -> Problem:
    """The problem of a problem file (``FORMAT.md``); the files it names (``path.csv``,
    ``path.ros_path``) are found relative to its directory."""
    return Problem.read(_os.fspath(path))


def refine(robot: Robot, path: PathSpec, wheel_speed: float, **kwargs: Any) -> Refined:
    """``problem(robot, path, wheel_speed, **kwargs).refine()``: the refined timing law of
    the objective (default ``time_optimal``)."""
    return problem(robot, path, wheel_speed, **kwargs).refine()


def simulate(
    problem: Problem,
    timing: Optional[Refined] = None,
    *,
    max_time: Optional[float] = None,
    every: int = 1,
) -> SimResult:
    """``problem.simulate(timing, max_time, every)``: the follower on the problem."""
    return problem.simulate(timing, max_time, every)


def check(problem: Problem) -> Dict[str, Any]:
    """The compatibility verdicts of the problem (Theorems I and II and the exact
    heading-aware check), as the command-line tool's ``check`` prints them."""
    return _json.loads(problem.check_json())
