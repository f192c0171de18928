"""Scenario files: one YAML file is the source of truth of a run (world, plant, controller).

Both ``sim_node`` (the world it simulates) and ``mic_node`` (the models and gains it
controls with) read the same file, so the two can never disagree about arm models, grasp
offsets or the object. Everything is validated on load: a bad file raises
:class:`ScenarioError` with one line naming the file, the key and the problem, e.g.
``paper_1dof.yaml: arms[0].initial_q: expected 1 numbers, got 2``.

URDF references may be ``package://<pkg>/<path>`` (ament index), ``pybullet_data://<path>``
(the URDFs PyBullet ships) or a path relative to the scenario file. No ROS is imported here
unless a ``package://`` reference has to be resolved.

The format is documented key by key in ``config/scenarios/README.md``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import yaml

from mic_controller.core.spatial import rotation_from_vector

T = TypeVar("T")

AXIS_NAMES = {"x": 0, "y": 1, "z": 2, "rx": 3, "ry": 4, "rz": 5}
LAWS = ("mic", "oic", "impedance")
ESTIMATORS = ("exact", "fd1", "fd2", "fd3", "desired", "commanded")


class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message names the file, key and problem."""


# --------------------------------------------------------------------------- reading helpers


class _Loader(yaml.SafeLoader):
    """YAML 1.2 floats: PyYAML (YAML 1.1) reads ``2.0e4`` (no exponent sign) as a string."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


def read_yaml(text: str) -> Any:
    """Parse YAML with 1.2-style floats (``1e5`` is a number)."""
    return yaml.load(text, Loader=_Loader)


class _Node:
    """A YAML mapping with its key path, so that every error can name the key."""

    def __init__(self, data: Any, path: str, source: str) -> None:
        self.path = path
        self.source = source
        if not isinstance(data, Mapping):
            self.fail(f"expected a mapping, got {type(data).__name__}")
        self.data: Mapping[str, Any] = data
        self._used: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def fail(self, message: str, key: str | None = None) -> None:
        where = self.key(key) if key else (self.path or "<top level>")
        raise ScenarioError(f"{self.source}: {where}: {message}")

    def has(self, name: str) -> bool:
        return name in self.data

    def raw(self, name: str, default: Any = ...) -> Any:
        self._used.add(name)
        if name not in self.data or self.data[name] is None:
            if default is ...:
                self.fail("missing value", name)
            return default
        return self.data[name]

    def child(self, name: str, default: Any = ...) -> _Node:
        return _Node(self.raw(name, default), self.key(name), self.source)

    def children(self, name: str) -> list[_Node]:
        items = self.raw(name)
        if not isinstance(items, list) or not items:
            self.fail("expected a non-empty list", name)
        return [_Node(item, f"{self.key(name)}[{i}]", self.source) for i, item in enumerate(items)]

    def number(
        self,
        name: str,
        default: float | None = None,
        minimum: float | None = None,
        maximum: float | None = None,
        exclusive_minimum: bool = False,
    ) -> float:
        value = self.raw(name, ... if default is None else default)
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.fail(f"expected a number, got {value!r}", name)
        number = float(value)
        if not math.isfinite(number):
            self.fail(f"expected a finite number, got {value!r}", name)
        if minimum is not None and (number < minimum or (exclusive_minimum and number == minimum)):
            self.fail(
                f"must be {'>' if exclusive_minimum else '>='} {minimum:g}, got {value!r}", name
            )
        if maximum is not None and number > maximum:
            self.fail(f"must be <= {maximum:g}, got {value!r}", name)
        return number

    def integer(self, name: str, default: int | None = None, minimum: int | None = None) -> int:
        value = self.raw(name, ... if default is None else default)
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(f"expected an integer, got {value!r}", name)
        if minimum is not None and value < minimum:
            self.fail(f"must be >= {minimum}, got {value!r}", name)
        return int(value)

    def string(
        self, name: str, default: str | None = None, choices: Sequence[str] | None = None
    ) -> str:
        value = self.raw(name, ... if default is None else default)
        if not isinstance(value, str) or not value:
            self.fail(f"expected a non-empty string, got {value!r}", name)
        if choices is not None and value not in choices:
            self.fail(f"must be one of {', '.join(choices)}, got {value!r}", name)
        return str(value)

    def boolean(self, name: str, default: bool | None = None) -> bool:
        value = self.raw(name, ... if default is None else default)
        if not isinstance(value, bool):
            self.fail(f"expected true or false, got {value!r}", name)
        return bool(value)

    def vector(
        self,
        name: str,
        length: int | None = None,
        default: Sequence[float] | None = None,
        minimum: float | None = None,
    ) -> np.ndarray:
        value = self.raw(name, ... if default is None else list(default))
        if isinstance(value, int | float) and not isinstance(value, bool) and length is not None:
            value = [value] * length  # a scalar for a whole vector
        if not isinstance(value, list) or any(
            isinstance(v, bool) or not isinstance(v, int | float) for v in value
        ):
            self.fail(f"expected a list of numbers, got {value!r}", name)
        if length is not None and len(value) != length:
            self.fail(f"expected {length} numbers, got {len(value)}", name)
        array = np.asarray(value, dtype=np.float64)
        if not np.all(np.isfinite(array)):
            self.fail(f"expected finite numbers, got {value!r}", name)
        if minimum is not None and np.any(array < minimum):
            self.fail(f"every entry must be >= {minimum:g}, got {value!r}", name)
        return array

    def strings(self, name: str, default: Sequence[str] | None = None) -> list[str]:
        value = self.raw(name, ... if default is None else list(default))
        if (
            not isinstance(value, list)
            or not value
            or any(not isinstance(v, str) or not v for v in value)
        ):
            self.fail(f"expected a non-empty list of names, got {value!r}", name)
        if len(set(value)) != len(value):
            self.fail(f"names must be unique, got {value!r}", name)
        return [str(v) for v in value]

    def check_unknown(self) -> None:
        unknown = sorted(set(self.data) - self._used)
        if unknown:
            self.fail(f"unknown key(s) {', '.join(unknown)}")


def _with_node(node: _Node, build: Callable[[_Node], T]) -> T:
    result = build(node)
    node.check_unknown()
    return result


# --------------------------------------------------------------------------- the model


@dataclass(frozen=True)
class ArmSpec:
    """One arm: its controller model (URDF), placement, joints and limits."""

    name: str
    urdf: Path
    ee_frame: str
    joints: list[str]
    base_position: np.ndarray
    base_rotation: np.ndarray
    initial_q: np.ndarray
    task_axes: list[int]
    effort_limits: np.ndarray | None  # None: from the URDF
    ee_offset_position: np.ndarray
    ee_offset_rotation: np.ndarray
    posture_stiffness: float
    posture_damping: float


@dataclass(frozen=True)
class ObjectSpec:
    """The manipulated object: a box of ``size`` [m], ``mass`` [kg], inertia about the COM [kg m^2]."""

    shape: str
    size: np.ndarray
    mass: float
    inertia: np.ndarray  # 3x3, body frame
    initial_position: np.ndarray
    initial_rotation: np.ndarray


@dataclass(frozen=True)
class GraspSpec:
    """Where ``arm`` holds the object (object body frame) and how compliantly.

    ``rigid``: a fixed constraint; otherwise a 6-DOF spring-damper with ``stiffness``
    [N/m x3, N m/rad x3] and ``damping`` [N s/m x3, N m s/rad x3] between the end-effector
    frame and the grasp frame.
    """

    arm: str
    position: np.ndarray
    rotation: np.ndarray
    rigid: bool
    stiffness: np.ndarray
    damping: np.ndarray


@dataclass(frozen=True)
class ObstacleSpec:
    """A wall: the plane through ``position`` [m] with unit ``normal`` pointing out of the wall
    (towards where the object comes from). ``model``: ``penalty`` (f = k (penetration) + b
    (penetration rate), as the paper's Eq. 23) or ``bullet`` (PyBullet's contact solver)."""

    kind: str
    position: np.ndarray
    normal: np.ndarray
    size: np.ndarray
    model: str
    stiffness: float
    damping: float


@dataclass(frozen=True)
class PhysicsSpec:
    control_rate_hz: float
    substeps: int
    gravity: np.ndarray
    solver_iterations: int

    @property
    def control_period_s(self) -> float:
        return 1.0 / self.control_rate_hz

    @property
    def physics_step_s(self) -> float:
        return 1.0 / (self.control_rate_hz * self.substeps)


@dataclass(frozen=True)
class ChainPlantSpec:
    """The paper's Sec. IV plant: manipulator m1 -k1,b1- end-effector m2, both on the arm's
    one prismatic joint axis (world x). The k2,b2 flexibility to the object is the grasp's."""

    manipulator_mass: float
    end_effector_mass: float
    stiffness: float
    damping: float
    rest_length: float


@dataclass(frozen=True)
class ActuatorSpec:
    """Actuator dynamics between the commanded and the applied effort.

    ``none``, or ``butterworth2``: w0^2 / (s^2 + sqrt(2) w0 s + w0^2) (paper Eq. 22)."""

    kind: str
    cutoff_rad_s: float


@dataclass(frozen=True)
class SensorSpec:
    """Gaussian noise (standard deviations) and constant biases of the sensors, seeded."""

    seed: int
    joint_position_noise: float
    joint_velocity_noise: float
    wrench_force_noise: float
    wrench_torque_noise: float
    wrench_force_bias: np.ndarray
    object_position_noise: float
    object_orientation_noise: float
    object_velocity_noise: float


@dataclass(frozen=True)
class TrajectorySpec:
    """The desired object motion: ``exponential`` (the paper's 1 - e^-t), ``minimum_jerk``,
    ``hold``, or a ``sequence`` of those (``pieces``, each with a ``start`` time [s])."""

    kind: str
    start_position: np.ndarray
    goal_position: np.ndarray
    start_rotation: np.ndarray
    goal_rotation: np.ndarray
    time_constant: float
    duration: float
    t0: float
    pieces: tuple[TrajectorySpec, ...] = ()


@dataclass(frozen=True)
class GainsSpec:
    m_des: np.ndarray  # 6 (diagonal)
    k_d: np.ndarray
    k_p: np.ndarray


@dataclass(frozen=True)
class ControllerSpec:
    law: str
    object_gains: GainsSpec
    ee_gains: GainsSpec
    estimator: str
    estimator_filter_hz: float | None
    squeeze_pairs: list[tuple[int, int]]
    squeeze_forces: list[float]


@dataclass(frozen=True)
class WatchdogSpec:
    """When commands stop for ``command_timeout_s`` [s, wall clock] the arms are held:
    ``damping`` (zero effort plus joint damping ``hold_damping`` [N m s/rad]) or ``gravity``
    (gravity compensation plus that damping).

    In lockstep the world does not move while the bridge waits for a tick's answer, so there
    the hold engages only after ``lockstep_timeout_s`` [s, wall clock] without one: a stall of
    the machine (one of 0.34 s was seen in the test suite, with the commands then back) must
    not change a run that is deterministic, and a controller that is gone is still held."""

    command_timeout_s: float
    hold: str
    hold_damping: float
    lockstep_timeout_s: float = 2.0

    def timeout_s(self, lockstep: bool) -> float:
        """The hold's timeout [s, wall clock] in lockstep or in real time."""
        return self.lockstep_timeout_s if lockstep else self.command_timeout_s


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    source: Path
    duration_s: float
    physics: PhysicsSpec
    arms: list[ArmSpec]
    object: ObjectSpec
    grasps: list[GraspSpec]
    obstacle: ObstacleSpec | None
    plant: ChainPlantSpec | None
    actuator: ActuatorSpec
    sensors: SensorSpec
    trajectory: TrajectorySpec
    controller: ControllerSpec
    watchdog: WatchdogSpec
    raw: Mapping[str, Any] = field(repr=False, default_factory=dict)

    def arm(self, name: str) -> ArmSpec:
        for arm in self.arms:
            if arm.name == name:
                return arm
        raise KeyError(name)

    def grasp_for(self, arm: str) -> GraspSpec:
        for grasp in self.grasps:
            if grasp.arm == arm:
                return grasp
        raise KeyError(arm)


# --------------------------------------------------------------------------- parsing


def rotation_from_rpy(rpy: np.ndarray) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll), the URDF convention [rad]."""
    roll, pitch, yaw = (float(a) for a in rpy)
    rx = rotation_from_vector(np.array([roll, 0.0, 0.0]))
    ry = rotation_from_vector(np.array([0.0, pitch, 0.0]))
    rz = rotation_from_vector(np.array([0.0, 0.0, yaw]))
    return np.asarray(rz @ ry @ rx, dtype=np.float64)


def resolve_resource(reference: str, relative_to: Path) -> Path:
    """A file named by ``package://``, ``pybullet_data://`` or a (relative) path."""
    if reference.startswith("package://"):
        package, _, rest = reference[len("package://") :].partition("/")
        from ament_index_python.packages import (  # noqa: PLC0415 - only when asked for
            PackageNotFoundError,
            get_package_share_directory,
        )

        try:
            return Path(get_package_share_directory(package)) / rest
        except PackageNotFoundError as exc:
            raise FileNotFoundError(f"package {package!r} not found in the ament index") from exc
    if reference.startswith("pybullet_data://"):
        import pybullet_data  # noqa: PLC0415 - the simulator's data, only when asked for

        return Path(pybullet_data.getDataPath()) / reference[len("pybullet_data://") :]
    path = Path(reference)
    return path if path.is_absolute() else (relative_to / path)


def _gains(node: _Node) -> GainsSpec:
    return GainsSpec(
        node.vector("m_des", 6, minimum=0.0),
        node.vector("k_d", 6, minimum=0.0),
        node.vector("k_p", 6, minimum=0.0),
    )


def _trajectory(node: _Node, initial_position: np.ndarray) -> TrajectorySpec:
    kind = node.string("type", choices=("exponential", "minimum_jerk", "hold", "sequence"))
    pieces: tuple[TrajectorySpec, ...] = ()
    if kind == "sequence":
        pieces = tuple(
            _with_node(p, lambda n: _trajectory(n, initial_position))
            for p in node.children("pieces")
        )
    start = node.vector("start_position", 3, default=initial_position.tolist())
    goal = node.vector("goal_position", 3, default=start.tolist())
    if kind in ("exponential", "minimum_jerk") and not node.has("goal_position"):
        node.fail("missing value", "goal_position")
    return TrajectorySpec(
        kind=kind,
        start_position=start,
        goal_position=goal,
        start_rotation=rotation_from_rpy(node.vector("start_rpy", 3, default=[0.0, 0.0, 0.0])),
        goal_rotation=rotation_from_rpy(node.vector("goal_rpy", 3, default=[0.0, 0.0, 0.0])),
        time_constant=node.number("time_constant", 1.0, minimum=0.0, exclusive_minimum=True),
        duration=node.number("duration", 1.0, minimum=0.0, exclusive_minimum=True),
        t0=node.number("start", 0.0, minimum=0.0),
        pieces=pieces,
    )


def _arm(node: _Node, base_dir: Path) -> ArmSpec:
    urdf_ref = node.string("urdf")
    try:
        urdf = resolve_resource(urdf_ref, base_dir)
    except FileNotFoundError as exc:
        node.fail(str(exc), "urdf")
    if not urdf.is_file():
        node.fail(f"no such file {str(urdf)!r}", "urdf")
    joints = node.strings("joints")
    n = len(joints)
    axes_raw = node.raw("task_axes", ["x", "y", "z", "rx", "ry", "rz"])
    if not isinstance(axes_raw, list) or not axes_raw or any(a not in AXIS_NAMES for a in axes_raw):
        node.fail(
            f"expected a list of axes from {', '.join(AXIS_NAMES)}, got {axes_raw!r}", "task_axes"
        )
    if len(set(axes_raw)) != len(axes_raw):
        node.fail(f"axes must be unique, got {axes_raw!r}", "task_axes")
    limits = node.vector("effort_limits", n, minimum=0.0) if node.has("effort_limits") else None
    return ArmSpec(
        name=node.string("name"),
        urdf=urdf,
        ee_frame=node.string("ee_frame"),
        joints=joints,
        base_position=node.vector("base_position", 3, default=[0.0, 0.0, 0.0]),
        base_rotation=rotation_from_rpy(node.vector("base_rpy", 3, default=[0.0, 0.0, 0.0])),
        initial_q=node.vector("initial_q", n),
        task_axes=[AXIS_NAMES[a] for a in axes_raw],
        effort_limits=limits,
        ee_offset_position=node.vector("ee_offset_position", 3, default=[0.0, 0.0, 0.0]),
        ee_offset_rotation=rotation_from_rpy(
            node.vector("ee_offset_rpy", 3, default=[0.0, 0.0, 0.0])
        ),
        posture_stiffness=node.number("posture_stiffness", 0.0, minimum=0.0),
        posture_damping=node.number("posture_damping", 0.0, minimum=0.0),
    )


def _object(node: _Node) -> ObjectSpec:
    shape = node.string("shape", "box", choices=("box",))
    size = node.vector("size", 3, minimum=0.0)
    mass = node.number("mass", minimum=0.0, exclusive_minimum=True)
    if node.has("inertia"):
        inertia_diag = node.vector("inertia", 3, minimum=0.0)
    else:  # a solid box
        x, y, z = size
        inertia_diag = mass / 12.0 * np.array([y * y + z * z, x * x + z * z, x * x + y * y])
    return ObjectSpec(
        shape=shape,
        size=size,
        mass=mass,
        inertia=np.diag(inertia_diag),
        initial_position=node.vector("initial_position", 3),
        initial_rotation=rotation_from_rpy(node.vector("initial_rpy", 3, default=[0.0, 0.0, 0.0])),
    )


def _grasp(node: _Node, arm_names: list[str]) -> GraspSpec:
    arm = node.string("arm", choices=arm_names)
    rigid = node.boolean("rigid", False)
    stiffness = node.vector("stiffness", 6, default=[0.0] * 6, minimum=0.0)
    damping = node.vector("damping", 6, default=[0.0] * 6, minimum=0.0)
    if not rigid and not node.has("stiffness"):
        node.fail("a compliant grasp needs stiffness (or set rigid: true)", "stiffness")
    return GraspSpec(
        arm=arm,
        position=node.vector("position", 3),
        rotation=rotation_from_rpy(node.vector("rpy", 3, default=[0.0, 0.0, 0.0])),
        rigid=rigid,
        stiffness=stiffness,
        damping=damping,
    )


def _obstacle(node: _Node) -> ObstacleSpec:
    normal = node.vector("normal", 3)
    scale = float(np.max(np.abs(normal)))  # normalised in two steps: no overflow near 1e308
    norm = scale * float(np.linalg.norm(normal / scale)) if scale > 0.0 else 0.0
    if not norm >= 1e-9:
        node.fail("must be a non-zero vector", "normal")
    return ObstacleSpec(
        kind=node.string("type", "wall", choices=("wall",)),
        position=node.vector("position", 3),
        normal=normal / norm,
        size=node.vector("size", 3, default=[0.05, 1.0, 1.0], minimum=0.0),
        model=node.string("model", "penalty", choices=("penalty", "bullet")),
        stiffness=node.number("stiffness", minimum=0.0, exclusive_minimum=True),
        damping=node.number("damping", 0.0, minimum=0.0),
    )


def parse_scenario(data: Any, source: Path) -> Scenario:
    """Build and validate a :class:`Scenario` from parsed YAML ``data``."""
    top = _Node(data, "", source.name)
    base_dir = source.parent
    physics = _with_node(
        top.child("physics"),
        lambda n: PhysicsSpec(
            control_rate_hz=n.number("control_rate_hz", 1000.0, minimum=1.0),
            substeps=n.integer("substeps", 1, minimum=1),
            gravity=n.vector("gravity", 3, default=[0.0, 0.0, -9.81]),
            solver_iterations=n.integer("solver_iterations", 50, minimum=1),
        ),
    )
    arms = [_with_node(a, lambda n: _arm(n, base_dir)) for a in top.children("arms")]
    names = [a.name for a in arms]
    if len(set(names)) != len(names):
        top.fail(f"arm names must be unique, got {names}", "arms")
    obj = _with_node(top.child("object"), _object)
    grasps = [_with_node(g, lambda n: _grasp(n, names)) for g in top.children("grasps")]
    if sorted(g.arm for g in grasps) != sorted(names):
        top.fail(f"need exactly one grasp per arm ({', '.join(names)})", "grasps")
    grasps.sort(key=lambda g: names.index(g.arm))
    obstacle = _with_node(top.child("obstacle"), _obstacle) if top.has("obstacle") else None
    plant = None
    if top.has("plant"):
        plant = _with_node(
            top.child("plant"),
            lambda n: (
                n.string("type", choices=("chain_1dof",)),
                ChainPlantSpec(
                    manipulator_mass=n.number(
                        "manipulator_mass", minimum=0.0, exclusive_minimum=True
                    ),
                    end_effector_mass=n.number(
                        "end_effector_mass", minimum=0.0, exclusive_minimum=True
                    ),
                    stiffness=n.number("stiffness", minimum=0.0, exclusive_minimum=True),
                    damping=n.number("damping", 0.0, minimum=0.0),
                    rest_length=n.number("rest_length", 0.0),
                ),
            )[1],
        )
        if len(arms) != 1 or len(arms[0].joints) != 1:
            top.fail("a chain_1dof plant has exactly one arm with one joint", "plant")
    actuator = _with_node(
        top.child("actuator", {"type": "none"}),
        lambda n: ActuatorSpec(
            kind=n.string("type", "none", choices=("none", "butterworth2")),
            cutoff_rad_s=n.number("cutoff_rad_s", 30.0, minimum=0.0, exclusive_minimum=True),
        ),
    )
    sensors = _with_node(
        top.child("sensors", {}),
        lambda n: SensorSpec(
            seed=n.integer("seed", 0, minimum=0),
            joint_position_noise=n.number("joint_position_noise", 0.0, minimum=0.0),
            joint_velocity_noise=n.number("joint_velocity_noise", 0.0, minimum=0.0),
            wrench_force_noise=n.number("wrench_force_noise", 0.0, minimum=0.0),
            wrench_torque_noise=n.number("wrench_torque_noise", 0.0, minimum=0.0),
            wrench_force_bias=n.vector("wrench_force_bias", 3, default=[0.0, 0.0, 0.0]),
            object_position_noise=n.number("object_position_noise", 0.0, minimum=0.0),
            object_orientation_noise=n.number("object_orientation_noise", 0.0, minimum=0.0),
            object_velocity_noise=n.number("object_velocity_noise", 0.0, minimum=0.0),
        ),
    )
    trajectory = _with_node(top.child("trajectory"), lambda n: _trajectory(n, obj.initial_position))
    ctl_node = top.child("controller")

    def controller(n: _Node) -> ControllerSpec:
        object_gains = _with_node(n.child("object_gains"), _gains)
        ee_gains = _with_node(n.child("ee_gains"), _gains) if n.has("ee_gains") else object_gains
        pairs_raw = n.raw("squeeze_pairs", [])
        if not isinstance(pairs_raw, list) or any(
            not isinstance(p, list)
            or len(p) != 2
            or any(not isinstance(i, int) or not 0 <= i < len(arms) for i in p)
            for p in pairs_raw
        ):
            n.fail(f"expected a list of [i, j] arm index pairs, got {pairs_raw!r}", "squeeze_pairs")
        for i, j in pairs_raw:
            if i == j:
                n.fail(f"pair [{i}, {j}] must join two different arms", "squeeze_pairs")
            # The squeeze force acts along the line between the two grasp points (Eq. 11).
            if np.max(np.abs(grasps[i].position - grasps[j].position)) < 1e-9:
                n.fail(
                    f"pair [{i}, {j}]: the grasp points of {grasps[i].arm} and {grasps[j].arm} "
                    "coincide, so no squeeze direction exists",
                    "squeeze_pairs",
                )
        forces = n.vector("squeeze_forces", len(pairs_raw), default=[0.0] * len(pairs_raw))
        return ControllerSpec(
            law=n.string("law", "mic", choices=LAWS),
            object_gains=object_gains,
            ee_gains=ee_gains,
            estimator=n.string("estimator", "exact", choices=ESTIMATORS),
            estimator_filter_hz=n.number("estimator_filter_hz", minimum=0.0, exclusive_minimum=True)
            if n.has("estimator_filter_hz")
            else None,
            squeeze_pairs=[(int(p[0]), int(p[1])) for p in pairs_raw],
            squeeze_forces=[float(f) for f in forces],
        )

    ctl = _with_node(ctl_node, controller)
    watchdog = _with_node(
        top.child("watchdog", {}),
        lambda n: WatchdogSpec(
            command_timeout_s=n.number(
                "command_timeout_s", 0.1, minimum=0.0, exclusive_minimum=True
            ),
            hold=n.string("hold", "gravity", choices=("damping", "gravity")),
            hold_damping=n.number("hold_damping", 5.0, minimum=0.0),
            lockstep_timeout_s=n.number(
                "lockstep_timeout_s", 2.0, minimum=0.0, exclusive_minimum=True
            ),
        ),
    )
    scenario = Scenario(
        name=top.string("name"),
        description=top.string("description", "-"),
        source=source,
        duration_s=top.number("duration_s", minimum=0.0, exclusive_minimum=True),
        physics=physics,
        arms=arms,
        object=obj,
        grasps=grasps,
        obstacle=obstacle,
        plant=plant,
        actuator=actuator,
        sensors=sensors,
        trajectory=trajectory,
        controller=ctl,
        watchdog=watchdog,
        raw=data,
    )
    top.check_unknown()
    return scenario


def scenario_search_path() -> list[Path]:
    """Where scenario names are looked up: the source tree's config/, then the installed share."""
    paths = [Path(__file__).resolve().parents[3] / "config" / "scenarios"]
    try:
        from ament_index_python.packages import get_package_share_directory  # noqa: PLC0415

        paths.append(Path(get_package_share_directory("mic_sim_bridge")) / "config" / "scenarios")
    except (ImportError, LookupError, ValueError):
        pass
    return paths


def find_scenario(name_or_path: str) -> Path:
    """The file of a scenario given as a path or as a name (``paper_1dof``)."""
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") or "/" in name_or_path:
        if not path.is_file():
            raise ScenarioError(f"scenario file {name_or_path!r} does not exist")
        return path
    for directory in scenario_search_path():
        candidate = directory / f"{name_or_path}.yaml"
        if candidate.is_file():
            return candidate
    known = sorted({p.stem for d in scenario_search_path() if d.is_dir() for p in d.glob("*.yaml")})
    raise ScenarioError(f"unknown scenario {name_or_path!r} (known: {', '.join(known) or 'none'})")


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Read, parse and validate a scenario file; raises :class:`ScenarioError` naming the problem."""
    path = find_scenario(str(name_or_path))
    try:
        data = read_yaml(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark is not None else ""
        raise ScenarioError(
            f"{path.name}:{where} not valid YAML: {getattr(exc, 'problem', exc)}"
        ) from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read: {exc.strerror}") from None
    return parse_scenario(data, path.resolve())
