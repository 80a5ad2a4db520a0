"""Typed configuration of the simulated task.

These dataclasses are the schema (types, structure, range checks); every number of the
scene, the controller, the task and the noise model has one home, the YAML:
`conf/train/simulation.yaml` (shared by every noise level) and `conf/train/env/<level>.yaml`.
The YAML is merged onto the schema, so a typo, a wrong type or a missing value in a config
file fails on load, naming the key.
Lengths are metres, angles radians unless a name says `_deg`, masses kilograms.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import List, Optional

from omegaconf import MISSING


# --------------------------------------------------------------------------------------- scene
@dataclass
class ContactConfig:
    """MuJoCo contact values of a geom. A contact takes the larger condim and, per component,
    the larger friction of its two geoms, and the mean of their solref/solimp."""

    friction: List[float] = MISSING  # sliding, torsional, rolling
    condim: int = MISSING
    solref: List[float] = MISSING
    solimp: List[float] = MISSING


@dataclass
class PerArm:
    """One contact per arm (the reference's two arms grip differently)."""

    left: ContactConfig = field(default_factory=ContactConfig)
    right: ContactConfig = field(default_factory=ContactConfig)


@dataclass
class PhysicsConfig:
    timestep: float = MISSING
    n_substeps: int = MISSING  # physics steps per control step (9 ms control period)
    solver: str = MISSING
    cone: str = MISSING
    impratio: float = MISSING
    iterations: int = MISSING
    ls_iterations: int = MISSING
    tolerance: float = MISSING
    noslip_iterations: int = MISSING
    gravity: List[float] = MISSING


@dataclass
class TorsoConfig:
    column_height: float = MISSING
    column_radius: float = MISSING
    mass: float = MISSING
    armature: float = MISSING


@dataclass
class ArmConfig:
    """UR5 kinematics as in the authors' reference implementation: fixed body rotations give the
    zero posture."""

    base_pos_right: List[float] = MISSING
    base_pitch: float = MISSING  # right arm +45 deg about y, left arm mirrored
    # link offsets (parent frame) of link1..link6 for the right arm; the left arm mirrors x.
    link_offsets: List[List[float]] = MISSING
    # fixed body rotations of the right arm (axis, angle); the left arm negates the angles and
    # drops link1's half turn (as the reference does).
    link_rotations: List[List[float]] = MISSING
    joint_axes: List[List[float]] = MISSING
    # UR5 datasheet link masses (shoulder, upper arm, forearm, wrist 1-3)
    link_masses: List[float] = MISSING
    # collision capsule radius per link (inertia follows from these solid capsules)
    link_radii: List[float] = MISSING
    joint_range: float = MISSING
    # reflected rotor inertia of the geared joint motors; it also makes the OSC's rotational
    # stiffness (proportional to the task-space inertia) hold the wrist against the load
    armature: float = MISSING
    joint_damping: float = MISSING


@dataclass
class GripperConfig:
    """A Robotiq 2F-85-like parallel gripper: two pads on coupled slides, constant force."""

    stroke: float = MISSING
    pad_half_size: List[float] = MISSING
    flange_to_pad_centre: float = MISSING  # along the approach axis
    body_radius: float = MISSING
    body_length: float = MISSING
    body_mass: float = MISSING
    finger_mass: float = MISSING
    finger_damping: float = MISSING
    pad_contact: PerArm = field(default_factory=PerArm)
    close_force: float = MISSING  # N on each finger slide
    open_force: float = MISSING
    max_force: float = MISSING


@dataclass
class PegAdapterConfig:
    """The stationary adapter with four pins (the reference's dimensions): welded to the world,
    or a free body resting on the floor (`free`, with `mass` and a diagonal `inertia`)."""

    pos: List[float] = MISSING
    yaw_deg: float = MISSING
    plate_size: List[float] = MISSING
    stand_radius: float = MISSING
    stand_height: float = MISSING
    pin_radius: float = MISSING
    pin_shank: float = MISSING
    chamfer_radius: float = MISSING
    chamfer_height: float = MISSING
    tip_height: float = MISSING
    pin_segments: int = MISSING
    pin_xy: List[List[float]] = MISSING
    contact: ContactConfig = field(default_factory=ContactConfig)
    free: bool = MISSING
    mass: float = MISSING  # used when free
    inertia: List[float] = MISSING  # diagonal, used when free


@dataclass
class HoleAdapterConfig:
    """The free adapter with four holes, carried by both grippers (the reference's dimensions)."""

    mass: float = MISSING
    # diagonal inertia about the centre of mass `com` (body frame); null for either: a solid
    # bar's inertia about the bar's centre
    inertia: Optional[List[float]] = MISSING
    com: Optional[List[float]] = MISSING
    bar_size: List[float] = MISSING
    handle_size: List[float] = MISSING
    handle_z: float = MISSING  # bottom of the handles
    handle_y_right: float = MISSING
    handle_y_left: float = MISSING
    flap_size: List[float] = MISSING
    # how each flap's hole is built: `box_ring` (`ring_pieces` boxes whose inner faces sit at
    # `hole_radius`, out to `ring_outer_radius`, then four strips) or `prisms` (the reference's
    # profile: a `ring_pieces`-gon hole with its vertices at `hole_radius`, the flap tiled by one
    # convex prism per edge out to the flap's edge). A default: configs saved before the
    # setting existed were box rings
    hole_shape: str = "box_ring"
    hole_radius: float = MISSING
    ring_pieces: int = MISSING
    ring_outer_radius: float = MISSING
    hole_xy: List[List[float]] = MISSING
    contact: ContactConfig = field(default_factory=ContactConfig)  # bar and handles
    hole_contact: ContactConfig = field(default_factory=ContactConfig)  # the ring pieces


@dataclass
class SceneConfig:
    # which contact and inertial values (conf/train/scene/<variant>.yaml): `reference` (the
    # authors' reference implementation's) or `realistic` (a physically plausible grasp)
    variant: str = MISSING
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    torso: TorsoConfig = field(default_factory=TorsoConfig)
    arm: ArmConfig = field(default_factory=ArmConfig)
    gripper: GripperConfig = field(default_factory=GripperConfig)
    peg_adapter: PegAdapterConfig = field(default_factory=PegAdapterConfig)
    hole_adapter: HoleAdapterConfig = field(default_factory=HoleAdapterConfig)
    render_width: int = MISSING
    render_height: int = MISSING


# ---------------------------------------------------------------------------------- controller
@dataclass
class ControllerConfig:
    """Operational-space controller gains (the reference's values)."""

    kp: float = MISSING
    kv: float = MISSING
    ko: float = MISSING
    axis_stiffness: List[float] = MISSING
    max_lin_vel: float = MISSING
    max_ang_vel: float = MISSING
    admittance_gain: float = MISSING
    joint_damping: float = MISSING
    nullspace_damping: float = MISSING
    singular_eps: float = MISSING  # eigenvalues of J M^-1 J^T below this are dropped (pseudo-inverse)


# ----------------------------------------------------------------------------------------- task
@dataclass
class StartConfig:
    """Start randomisation of the holed adapter before the pick-up (the reference's ranges)."""

    x_range: List[float] = MISSING
    y_range: List[float] = MISSING
    yaw_deg_range: List[float] = MISSING
    lift_base: float = MISSING
    lift_extra: float = MISSING


@dataclass
class PickupConfig:
    """Scripted pick-up and transfer waypoints (flange offsets in the object's frame)."""

    grasp_y_left: float = MISSING
    grasp_y_right: float = MISSING
    approach_height: float = MISSING
    grasp_height: float = MISSING
    hover_height: float = MISSING  # transfer target above the peg adapter's frame
    open_time: float = MISSING
    squeeze_time: float = MISSING
    waypoint_min_steps: int = MISSING
    waypoint_tolerance: float = MISSING  # summed flange position error (m) that ends a waypoint
    waypoint_rot_tolerance: float = MISSING  # and each flange's rotation error (rad)
    waypoint_velocity_tolerance: float = MISSING  # and each flange's speed (m/s, rad/s)
    waypoint_max_time: float = MISSING  # simulated seconds
    transfer_max_time: float = MISSING
    # the transfer target moves along the straight line at this speed: the tracking error then
    # stays below the OSC's saturation, so the vertical stiffness holds the load's height
    transfer_speed: float = MISSING


@dataclass
class RewardConfig:
    pos_scale: float = MISSING
    quat_scale: float = MISSING
    time_penalty: float = MISSING
    success_bonus: float = MISSING


@dataclass
class SuccessConfig:
    """Two pin/hole pairs on the local -x side, pin point raised to the seated height."""

    points: List[List[float]] = MISSING
    seated_dz: float = MISSING
    tol_xy: float = MISSING
    tol_z: float = MISSING
    hover_pos_tol: float = MISSING
    hover_rot_tol: float = MISSING
    min_time: float = MISSING


@dataclass
class TaskConfig:
    train_horizon: int = MISSING
    eval_horizon: int = MISSING
    ewma_alpha: float = MISSING
    start: StartConfig = field(default_factory=StartConfig)
    pickup: PickupConfig = field(default_factory=PickupConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    success: SuccessConfig = field(default_factory=SuccessConfig)


# --------------------------------------------------------------------------------------- expert
@dataclass
class PIDConfig:
    p: float = MISSING
    i: float = MISSING
    d: float = MISSING
    integral_clamp: float = MISSING  # per-component clamp of the summed error


@dataclass
class ExpertConfig:
    """The two-stage expert of paper Alg. 1: path following, then insertion."""

    path: PIDConfig = field(default_factory=PIDConfig)
    insert: PIDConfig = field(default_factory=PIDConfig)
    insert_pre_gain: List[float] = MISSING
    # integral on the object-to-object rotation error during insertion (0 = the reference);
    # it removes the steady tilt the load puts on the compliant wrists
    insert_rot_i: float = MISSING
    insert_rot_clamp: float = MISSING


# ---------------------------------------------------------------------------------------- noise
@dataclass
class PoseNoiseConfig:
    """Uniform noise on a 3-vector (scale, then bias) and a roll/pitch/yaw on a rotation."""

    rpy_deg: float = MISSING
    scale: List[float] = MISSING
    bias: float = MISSING


@dataclass
class ObservationNoiseConfig(PoseNoiseConfig):
    force_scale: List[float] = MISSING
    force_bias: float = MISSING
    torque_scale: List[float] = MISSING
    torque_bias: float = MISSING


@dataclass
class NoiseConfig:
    action: PoseNoiseConfig = field(default_factory=PoseNoiseConfig)
    observation: ObservationNoiseConfig = field(default_factory=ObservationNoiseConfig)
    bias_per_episode: bool = MISSING  # False: i.i.d. per step as in the reference
    strong_grip: bool = MISSING  # True: squeeze 50 % harder, as the reference did in noisy envs
    strong_grip_factor: float = MISSING


# ----------------------------------------------------------------------------------------- root
@dataclass
class EnvConfig:
    name: str = MISSING
    scene: SceneConfig = field(default_factory=SceneConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    expert: ExpertConfig = field(default_factory=ExpertConfig)
    num_start_states: int = MISSING  # post-grasp start states drawn from when no demo set is given
    cache_dir: str = MISSING


# -------------------------------------------------------------------------------------- loading
REPO_DIR = __import__("pathlib").Path(__file__).resolve().parents[1]
CONF_ROOT = REPO_DIR / "conf"  # one folder per entry point: train/, evaluate/, video/, ...
CONF_DIR = CONF_ROOT / "train"  # train.py's config groups (env, algo, budget, ...)


def attempt_limit(n: int, max_attempts: int | None) -> int:
    """How many expert episodes a generated split may try for its `n` successes (a
    dataset-generation setting, checked here so that train.py checks it before it starts)."""
    if max_attempts is None:
        return 10 * n + 100
    if isinstance(max_attempts, bool) or not isinstance(max_attempts, int) or max_attempts < n:
        raise ValueError(f"max_attempts={max_attempts!r} must be an integer >= the {n} episodes "
                         f"asked for (or null: 10 n + 100)")
    return max_attempts


def env_levels() -> list[str]:
    """The selectable environments: every `conf/train/env/*.yaml`."""
    return sorted(p.stem for p in (CONF_DIR / "env").glob("*.yaml"))


DEFAULT_SCENE = "reference"


def scene_variants() -> list[str]:
    """The selectable scene variants: every `conf/train/scene/*.yaml`."""
    return sorted(p.stem for p in (CONF_DIR / "scene").glob("*.yaml"))


HOLE_SHAPES = ("box_ring", "prisms")
# scene settings added after datasets were made, with the value every earlier one had: at
# that value they leave a fingerprint as it was, so those datasets and records still match
SETTINGS_ADDED_SINCE_DATASETS = (("hole_adapter", "hole_shape", "box_ring"),)


def validate_env_config(cfg) -> EnvConfig:
    """Merge a (possibly partial) env config onto the typed schema; unknown keys or wrong
    types raise with the offending key named."""
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    schema = OmegaConf.structured(EnvConfig)
    try:
        merged = OmegaConf.merge(schema, cfg)
    except OmegaConfBaseException as err:
        raise ValueError(f"invalid environment config: {err}") from err
    obj: EnvConfig = OmegaConf.to_object(merged)
    _check_ranges(obj)
    return obj


def _check_ranges(c: EnvConfig) -> None:
    def need(ok: bool, key: str, why: str):
        if not ok:
            raise ValueError(f"invalid environment config: {key} {why}")

    p = c.scene.physics
    need(p.timestep > 0, "scene.physics.timestep", "must be > 0")
    h = c.scene.hole_adapter
    need(h.hole_shape in HOLE_SHAPES, "scene.hole_adapter.hole_shape",
         f"must be one of {', '.join(HOLE_SHAPES)}, got {h.hole_shape!r}")
    need(h.ring_pieces >= 8, "scene.hole_adapter.ring_pieces", "must be >= 8")
    need(0 < h.hole_radius < min(h.flap_size[:2]) / 2, "scene.hole_adapter.hole_radius",
         "must be > 0 and leave the flap around the hole")
    need(p.n_substeps >= 1, "scene.physics.n_substeps", "must be >= 1")
    need(c.task.train_horizon >= 1 and c.task.eval_horizon >= 1, "task.*_horizon", "must be >= 1")
    need(0 < c.task.ewma_alpha <= 1, "task.ewma_alpha", "must be in (0, 1]")
    need(c.num_start_states >= 1, "num_start_states", "must be >= 1")
    for name in ("action", "observation"):
        n = getattr(c.noise, name)
        need(all(math.isfinite(x) for x in (n.rpy_deg, n.bias, *n.scale)), f"noise.{name}",
             "must hold finite numbers (rpy_deg, bias, scale)")
        need(n.rpy_deg >= 0 and n.bias >= 0, f"noise.{name}", "rpy_deg and bias must be >= 0")
        need(len(n.scale) == 2 and n.scale[0] <= n.scale[1], f"noise.{name}.scale",
             "must be [low, high] with low <= high")


def load_env_config(name: str = "zero_noise", overrides: list[str] | None = None,
                    scene: str = DEFAULT_SCENE) -> EnvConfig:
    """Compose `conf/train/env/<name>.yaml` and `conf/train/scene/<scene>.yaml` (with their
    defaults) plus Hydra-style overrides of the env's keys."""
    levels = env_levels()
    if name not in levels:
        raise ValueError(f"unknown environment {name!r}; valid ones: {', '.join(levels)} "
                         f"(files in {CONF_DIR / 'env'})")
    variants = scene_variants()
    if scene not in variants:
        raise ValueError(f"unknown scene {scene!r}; valid ones: {', '.join(variants)} "
                         f"(files in {CONF_DIR / 'scene'})")
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    # a primary config inside a group lands under the group's package: prefix overrides with it
    ov = [o if o.startswith(("env.", "+env.", "~env.")) else f"env.{o}" for o in overrides or []]
    ov = [f"env={name}", f"scene={scene}"] + ov
    from hydra.errors import MissingConfigException

    try:
        gh = GlobalHydra.instance()
        try:
            if not gh.is_initialized():
                raise MissingConfigException("no Hydra app", "environment")
            cfg = compose(config_name="environment", overrides=ov)
        except MissingConfigException:
            # no app, or an app whose search path lacks conf/train/ (evaluate.py): compose
            # from conf/train/ on its own and give the app its Hydra back
            saved = gh.hydra if gh.is_initialized() else None
            gh.clear()
            try:
                with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
                    cfg = compose(config_name="environment", overrides=ov)
            finally:
                if saved is not None:
                    GlobalHydra.instance().initialize(saved)
    except Exception as err:  # hydra's composition errors name the bad override
        raise ValueError(f"bad environment override in {overrides}: {err}") from err
    return validate_env_config(cfg.env)
