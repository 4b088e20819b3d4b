"""Request and response models of the HTTP API (pydantic v2), with the paper's six-bar as example.

Defaults and ranges are not restated here: they come from `planner.contract` (max_step,
strategy) and from `refine.RefineOptions` / `refine.RANGES` (knots, time_limit_s). The models
are what the routers hand to the jobs and what the command line validates files with.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag, model_validator

import planner
import refine
from planner.examples import fig1_six_bars

_SIX = fig1_six_bars()["connected"]
EXAMPLE_LENGTHS = _SIX.lengths.tolist()
EXAMPLE_START = _SIX.start.tolist()
EXAMPLE_GOAL = _SIX.goal.tolist()

#: The longest search among obstacles a request may ask for (seconds).
MAX_SEARCH_SECONDS = 60.0

Lengths = list[float]
Config = list[float]
Strategy = Literal[planner.STRATEGIES]  # type: ignore[valid-type]
_REFINE = refine.RefineOptions()


def max_step_field() -> Any:
    lo, hi = planner.MAX_STEP_RANGE
    return Field(default=planner.DEFAULT_MAX_STEP, ge=lo, le=hi,
                 description="largest change of any angle between consecutive samples (radians)")


def search_seconds_field() -> Any:
    return Field(default=planner.DEFAULT_SEARCH_SECONDS, gt=0, le=MAX_SEARCH_SECONDS,
                 description="among obstacles, or over a linkage's inputs: how long the search may take (seconds)")


def resolution_field() -> Any:
    return Field(default=None, ge=2, description="among obstacles: the grid's cells per free diagonal (n <= 7; "
                                                  "default by n); a linkage with two or three inputs: cells per input")


def strategy_field() -> Any:
    return Field(default=planner.DEFAULT_STRATEGY, description="the planner's strategy (both are complete)")


def _refine_field(name: str, description: str) -> Any:
    lo, hi, _, open_low = refine.RANGES[name]
    low = {"gt": lo} if open_low else {"ge": lo}
    return Field(default=getattr(_REFINE, name), le=hi, description=description, **low)  # type: ignore[call-overload]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


Point = Annotated[list[float], Field(min_length=2, max_length=2)]
Units = Literal["rad", "deg"]
#: the series a path's answer can carry (`include`)
Series = Literal["link_angles", "joint_angles", "pivots", "coupler_points", "torques", "reactions", "positions"]


class CouplerPointModel(Strict):
    name: str
    link: int = Field(description="the link the point is fixed to")
    along: float = Field(default=0.0, description="fraction of the link's length along it, from its first pivot")
    normal: float = Field(default=0.0, description="fraction of the link's length to its left (R90 of the link)")


class LinkInertiaModel(Strict):
    mass: float = Field(ge=0, description="the link's mass")
    com: Point = Field(description="its centre of mass [along, normal], fractions of the link (as coupler points)")
    inertia: float = Field(ge=0, description="its moment of inertia about the centre of mass")


class PointLoadModel(Strict):
    point: str = Field(description="a coupler point's name")
    force: Point = Field(description="a constant force [fx, fy] there, in the mechanism's frame")


class LinkTorqueModel(Strict):
    link: int = Field(description="a moving link (1 to n - 1)")
    torque: float = Field(description="a constant torque on it")


class MechanismModel(Strict):
    """The designer's description (api.md, "Mechanisms"): pivots in loop order, link 0 (pivot 0 ->
    pivot 1) the base, joint i at pivot i; for the dynamics, mass properties, gravity, loads and
    the joints with motors (api.md, "Dynamics")."""

    pivots: list[Point] = Field(min_length=3, description="n points [x, y]: lengths and, without `start`, the start")
    joint_names: list[str] | None = Field(default=None, description="n distinct names (default J0, J1, ...)")
    joint_limits: list[Point | None] | None = Field(default=None, description="n entries [lo, hi] or null, on joint angles")
    coupler_points: list[CouplerPointModel] = Field(default_factory=list)
    inertia: list[LinkInertiaModel | None] | None = Field(
        default=None, description="per link: n entries (the base's is ignored and may be null), or n - 1 for the moving "
                                  "links 1 to n - 1")
    gravity: Point | None = Field(default=None, description="[gx, gy] in the mechanism's frame (default none)")
    loads: list[PointLoadModel | LinkTorqueModel] = Field(default_factory=list, description="constant loads")
    actuated: list[str | int] | None = Field(default=None, description="the joints that carry motors (names or indices): "
                                                                       "n - 3 for unique torques, more for least-norm")


#: The most joints and links of a linkage in a request (bounds its work with the constructions' own).
MAX_LINKAGE_PARTS = 200


class SliderModel(Strict):
    guide: str = Field(default="ground", description="the ground or the name of the link whose slot it runs in")
    axis: Point = Field(description="the slot's direction [dx, dy] in the guide's frame as drawn")


class LinkageJointModel(Strict):
    name: str
    at: Point = Field(description="its drawn position [x, y]")
    ground: bool = Field(default=False, description="a ground pin")
    slider: SliderModel | None = Field(default=None, description="a slider: the pin also runs in this slot")


class LinkageLinkModel(Strict):
    name: str
    joints: list[str] = Field(description="the joints on it (two or more; a slider in its slot too)")


class CrankInputModel(Strict):
    name: str
    crank: str = Field(description="the link it turns")
    at: str = Field(description="the pin it turns about")
    against: str = Field(default="ground", description="the link (or the ground) its angle is measured against")


class ActuatorInputModel(Strict):
    name: str
    actuator: list[str] = Field(min_length=2, max_length=2, description="the two pins whose distance it drives")
    stroke: Point = Field(description="[min, max] of that distance")


class SliderInputModel(Strict):
    name: str
    slider: str = Field(description="the slider joint whose coordinate it drives")


class LinkageCouplerPointModel(Strict):
    name: str
    link: str
    along: float = Field(default=0.0, description="fraction of the vector from the link's first joint to its second")
    normal: float = Field(default=0.0, description="fraction of that vector to its left")


class JointMassModel(Strict):
    mass: float = Field(ge=0, description="a point mass at the joint (a piston, a load); it rides on the first link "
                                          "the joint is fixed on")


class LinkagePointLoadModel(Strict):
    point: str = Field(description="a joint's or a coupler point's name")
    force: Point = Field(description="a constant force [fx, fy] there, in the mechanism's frame")


class LinkageLinkTorqueModel(Strict):
    link: str = Field(description="a link's name")
    torque: float = Field(description="a constant torque on it")


class BetweenForceModel(Strict):
    between: list[str] = Field(min_length=2, max_length=2, description="two joints")
    force: float = Field(description="a constant force along their line, positive pushing them apart (a spring, a "
                                     "passive cylinder)")


class LinkageMechanismModel(Strict):
    """A linkage given by joints, links and inputs (api.md, "Linkages")."""

    joints: list[LinkageJointModel] = Field(max_length=MAX_LINKAGE_PARTS, description="every joint, drawn")
    links: list[LinkageLinkModel] = Field(max_length=MAX_LINKAGE_PARTS, description="the rigid bodies")
    inputs: list[CrankInputModel | ActuatorInputModel | SliderInputModel] = Field(
        default_factory=list, description="what is driven: as many as the mobility")
    joint_limits: dict[str, Point] | None = Field(default=None, description="input name -> [lo, hi] (a crank's in `units`)")
    coupler_points: list[LinkageCouplerPointModel] = Field(default_factory=list)
    inertia: dict[str, LinkInertiaModel | JointMassModel] | None = Field(
        default=None, description="for the dynamics: a link's name -> {mass, com: [along, normal] (fractions of the "
                                  "vector from its first joint to its second), inertia}; a joint's name -> {mass}")
    gravity: Point | None = Field(default=None, description="[gx, gy] in the mechanism's frame (default none)")
    loads: list[LinkagePointLoadModel | LinkageLinkTorqueModel | BetweenForceModel] = Field(
        default_factory=list, description="constant loads: a force at a joint or coupler point, a torque on a link, a "
                                          "force between two joints")


class PylinkageMechanismModel(Strict):
    pylinkage: dict[str, Any] = Field(description="pylinkage's mechanism JSON (`mechanism_to_dict`), as it is")


def _mechanism_kind(value: Any) -> str | None:
    keys = value if isinstance(value, dict) else value.__dict__ if isinstance(value, BaseModel) else {}
    for tag in ("pivots", "joints", "pylinkage"):
        if tag in keys:
            return tag
    return None


AnyMechanism = Annotated[Annotated[MechanismModel, Tag("pivots")] | Annotated[LinkageMechanismModel, Tag("joints")]
                         | Annotated[PylinkageMechanismModel, Tag("pylinkage")],
                         Discriminator(_mechanism_kind, custom_error_type="mechanism_kind",
                                       custom_error_message="`mechanism` gives `pivots` (a single loop), `joints` and "
                                                            "`links` (a linkage), or `pylinkage`")]


class PositionsForm(Strict):
    positions: dict[str, Point] = Field(description="a linkage's every moving joint -> [x, y], matched to 1e-6")


class InputsForm(Strict):
    inputs: dict[str, float] = Field(description="a linkage's every input -> its value (`units` for cranks)")
    signs: Literal["start"] | dict[str, Literal[1, -1]] = Field(
        default="start", description="the start's orientation of every dyad, or joint -> +1 / -1 for some")


class LinkAnglesForm(Strict):
    link_angles: Config


class JointAnglesForm(Strict):
    joint_angles: Config = Field(description="n joint angles (theta_i - theta_{i-1}); link 0 keeps the base angle")


class PivotsForm(Strict):
    pivots: list[Point] = Field(description="n pivot positions; must give the mechanism's lengths to 1e-6")


class DrivenGoal(Strict):
    joints: dict[str, float] = Field(min_length=1, description="joint (name or index) -> its angle at the goal")
    assembly: Literal["start", "other"] = Field(default="start", description="the start's assembly, or the mirrored one")


Configuration = Config | LinkAnglesForm | JointAnglesForm | PivotsForm | PositionsForm | InputsForm

#: The most obstacles in a request, and vertices in a polygon (bounds on a request's work).
MAX_OBSTACLES = 1000
MAX_VERTICES = 1000


class DiscModel(Strict):
    center: Point
    radius: float = Field(ge=0, description="the disc's radius (the lengths' units)")


class ObstacleModel(Strict):
    """One obstacle (api.md, "Obstacles"): exactly one of `point`, `disc` and `polygon`."""

    name: str | None = Field(default=None, description="how answers name it (default #k, its index)")
    point: Point | None = None
    disc: DiscModel | None = None
    polygon: list[Point] | None = Field(default=None, min_length=3, max_length=MAX_VERTICES,
                                        description="a convex polygon's vertices, any order (the hull is taken)")

    @model_validator(mode="after")
    def _one_kind(self) -> ObstacleModel:
        if sum(x is not None for x in (self.point, self.disc, self.polygon)) != 1:
            raise ValueError("give exactly one of `point`, `disc` and `polygon`")
        return self


class Described(Strict):
    """`lengths` or `mechanism` (exactly one), the units of every angle, the series to return."""

    lengths: Lengths | None = Field(default=None, min_length=3, description="n positive link lengths, loop order, link 0 the base")
    mechanism: AnyMechanism | None = None
    units: Units = Field(default="rad", description="of every angle in and out of this request")
    include: list[Series] = Field(default_factory=lambda: ["link_angles"],  # type: ignore[arg-type]
                                  description="the series returned with a path")
    obstacles: list[ObstacleModel] | None = Field(
        default=None, max_length=MAX_OBSTACLES,
        description="points, discs and convex polygons: the planner's frame with `lengths`, the pivots' with `mechanism`")
    clearance: float = Field(default=0.0, ge=0, description="the distance every moving link keeps from every obstacle")
    link_width: float = Field(default=0.0, ge=0, description="the links' half-width (capsules)")
    actuated: list[str | int] | None = Field(default=None, description="the joints that carry motors, as "
                                                                       "`mechanism.actuated` (give one of the two)")

    @model_validator(mode="after")
    def _one_description(self) -> Described:
        if (self.lengths is None) == (self.mechanism is None):
            raise ValueError("give exactly one of `lengths` and `mechanism`")
        return self

    @property
    def links(self) -> int:
        """n, from whichever description was given."""
        m = self.mechanism
        if self.lengths is not None:
            return len(self.lengths)
        if isinstance(m, MechanismModel):
            return len(m.pivots)
        if isinstance(m, LinkageMechanismModel):
            return max(1, len(m.joints) + len(m.links))
        parts = m.pylinkage  # type: ignore[union-attr]
        return max(1, len(parts.get("joints") or []) + len(parts.get("links") or []))


class TopologyRequest(Described):
    configurations: list[Configuration] | None = Field(default=None, description="configurations to check")
    model_config = ConfigDict(json_schema_extra={"examples": [{"lengths": EXAMPLE_LENGTHS, "configurations": [EXAMPLE_START]}]})


class ConfigurationReport(BaseModel):
    valid: bool
    residual: float
    component: int
    winding: dict[str, int] | None = Field(default=None, description="with obstacles: the joint polygon's winding "
                                                                      "number about each (by name)")
    clearance: float | None = Field(default=None, description="with obstacles: the least distance of a moving link to "
                                                              "an obstacle, less the margin (< 0: it collides)")


class ClearanceModel(BaseModel):
    min: float = Field(description="the certified least clearance over the whole motion, between samples too, less "
                                   "the margin (clearance + link width)")
    sample: int = Field(description="the step (sample to sample + 1) where it is least")
    link: int
    obstacle: str


class CertificateModel(BaseModel):
    kind: Literal["component", "winding"]
    obstacle: str | None = Field(default=None, description="winding: the obstacle")
    start: int | None = Field(default=None, description="winding: the number at start")
    goal: int | None = Field(default=None, description="winding: the number at goal")


class SearchedModel(BaseModel):
    method: Literal["grid", "rrt_connect"]
    seconds: float
    samples: int = Field(description="configurations checked")
    resolution: int | None = Field(description="grid: cells per free diagonal of the grid that found the path, or of the "
                                               "finest one exhausted")
    cell: float | None = Field(default=None, description="grid: that grid's widest cell (the lengths' units)")
    nodes: int | None = Field(default=None, description="rrt_connect: the trees' nodes")
    guarantee: Literal["resolution", "none"] = Field(
        description="resolution: the grid at this resolution holds no path (resolution complete); none: nothing proved")


class LimitViolation(BaseModel):
    joint: str
    sample: int
    value: float = Field(description="the joint's angle there (the request's units)")
    limit: float = Field(description="the bound it passes (the request's units)")


class LimitsReport(BaseModel):
    ok: bool = Field(description="whether the path keeps every joint limit")
    violations: list[LimitViolation] = Field(description="the first few samples outside a limit")


class DeadPoint(BaseModel):
    between: list[int] = Field(description="the two samples around it (the same one twice where the angle only "
                                           "comes within 1e-3 rad of 0 or pi and turns back)")
    fraction: float = Field(description="where between them, 0 at the first, 1 at the second (linear)")
    sample: int = Field(description="the nearer of the two samples")
    transmission_angle: float = Field(description="0 or pi (0 or 180 in degrees): coupler and output collinear")


class FourBarReport(BaseModel):
    input_joint: str
    transmission_joint: str = Field(description="the joint between coupler and output")
    transmission_angle_min: float
    transmission_angle_max: float
    dead_points: list[DeadPoint] = Field(description="where the transmission angle reaches 0 or pi, between samples "
                                                     "too (the first 10)")


class PathReport(BaseModel):
    singularity_distance_min: float = Field(description="0 at a singular configuration, 1 best conditioned")
    clearance_min: float | None = Field(default=None, description="among obstacles: the certified least clearance "
                                                                  "of the motion, less the margin (the answer's clearance)")
    four_bar: FourBarReport | None = Field(default=None, description="four-bars only")


class DescribedAnswer(BaseModel):
    """What every answer carries about its description, and with a path its series, limits and
    report (`include` picks the series)."""

    joint_names: list[str]
    units: Units
    joint_angles: list[list[float]] | None = Field(default=None, description="K x n, when `include` asks")
    pivots: list[list[Point]] | None = Field(default=None, description="K x n x 2, when `include` asks")
    coupler_points: dict[str, list[Point]] | None = Field(default=None, description="name -> K x 2, when `include` asks")
    limits: LimitsReport | None = Field(default=None, description="with a path")
    report: PathReport | None = Field(default=None, description="with a path")


class TopologyResponse(DescribedAnswer):
    kind: Literal[planner.KINDS]  # type: ignore[valid-type]
    long_links: list[int]
    components: int
    dimension: int | None
    note: str
    configurations: list[ConfigurationReport]


class PlanRequest(Described):
    start: Configuration | None = Field(default=None, description="n absolute link angles closing to 1e-6, or a form; "
                                        "default the mechanism's pivots")
    goal: Configuration | DrivenGoal = Field(description="n absolute link angles sharing start's base angle, a form, "
                                                         "or driven joints")
    max_step: float = max_step_field()
    strategy: Strategy = strategy_field()
    search_seconds: float = search_seconds_field()
    resolution: int | None = resolution_field()
    model_config = ConfigDict(json_schema_extra={"examples": [{"lengths": EXAMPLE_LENGTHS, "start": EXAMPLE_START, "goal": EXAMPLE_GOAL}]})


class MoveModel(BaseModel):
    kind: str
    start: int
    end: int
    links: list[int]


class TopologySummary(BaseModel):
    kind: str
    long_links: list[int]


class PlanResponse(DescribedAnswer):
    exists: bool | None = Field(description="true with a path; false with a certificate; null (among obstacles) when "
                                            "the search found none and no certificate applies")
    topology: TopologySummary
    path: list[list[float]] | None
    moves: list[MoveModel]
    reason: str | None
    stats: dict[str, float | int | str]
    certificate: CertificateModel | None = Field(default=None, description="why no path exists, with its numbers")
    clearance: ClearanceModel | None = Field(default=None, description="with obstacles and a path")
    searched: SearchedModel | None = Field(default=None, description="with obstacles, when the search ran")


class LinkagePoint(BaseModel):
    input: str
    value: float = Field(description="the input's value there (`units` for a crank)")
    joint: str | None = Field(description="the joint the dyad in line places")
    links: list[str] = Field(description="the links that line up")
    inputs: dict[str, float] | None = Field(default=None, description="two or more inputs: every input's value there")
    sample: int | None = Field(default=None, description="in a path: the sample at it")


class CircuitCertificate(BaseModel):
    kind: Literal["circuits"]
    start: int
    goal: int
    ranges: dict[str, list[list[float]]] = Field(description="start, goal: the input's values on each circuit")


class LinkageClearanceModel(BaseModel):
    min: float = Field(description="the certified least clearance over the whole motion, between samples too, less "
                                   "the margin (clearance + link width)")
    sample: int = Field(description="the step (sample to sample + 1) where it is least")
    link: str = Field(description="the link's name")
    obstacle: str


class LinkagePlanResponse(BaseModel):
    """A linkage's plan (api.md, "Linkages")."""

    exists: bool | None = Field(description="true with a path; false with the circuits' certificate (one input); null "
                                            "when the grid over two or more inputs holds none (`searched` says how far)")
    reason: str | None
    stats: dict[str, float | int | str]
    path: list[list[float]] | None = Field(description="K x c coordinates, named by `coordinates`")
    coordinates: list[str] = Field(description="every input, every link's angle (<link>.angle), every slider's "
                                               "coordinate (<joint>.s)")
    positions: list[list[Point]] | None = Field(default=None, description="K x joints x 2, when `include` asks")
    coupler_points: dict[str, list[Point]] | None = Field(default=None, description="name -> K x 2, when `include` asks")
    circuit: dict[str, int] = Field(description="one input: start, goal: their circuits; count (empty with more inputs)")
    dead_points: list[LinkagePoint] = Field(description="every dead point the path passes")
    change_points: list[LinkagePoint] = Field(description="every change point the path passes")
    certificate: CircuitCertificate | None = None
    searched: SearchedModel | None = Field(default=None, description="two or more inputs: the certified grid searched")
    clearance: LinkageClearanceModel | None = Field(default=None, description="among obstacles: the path's certified "
                                                                              "clearance")
    joint_names: list[str]
    units: Units


class BranchModel(BaseModel):
    id: int
    signs: dict[str, int] = Field(description="the orientation of each dyad, by the joint it places")
    range: list[float] = Field(description="the input's values on it [lo, hi] (a crank's hi may pass 180 degrees)")
    ends: list[Literal["dead", "change", "limit"]] | None = Field(description="null: it closes after a full turn")


class CircuitModel(BaseModel):
    id: int
    drawn: bool
    full_turn: dict[str, bool]
    ranges: dict[str, list[list[float]]]
    dead_points: list[LinkagePoint]
    branches: list[BranchModel]


class LinkageConfigurationReport(BaseModel):
    valid: bool
    reason: str | None
    circuit: int | None
    branch: int | None


class LinkageTopologyResponse(BaseModel):
    """A linkage's topology: its circuits, certified (api.md, "Linkages")."""

    mobility: int
    inputs: list[str]
    circuits: list[CircuitModel]
    change_points: list[LinkagePoint]
    certificate: dict[str, Any] = Field(description="interval: the pieces certified and the resolution of the dead points")
    configurations: list[LinkageConfigurationReport]
    joint_names: list[str]
    units: Units
    coordinates: list[str]


class LinkageExample(BaseModel):
    name: str
    description: str
    mechanism: LinkageMechanismModel


class LinkageExamplesResponse(BaseModel):
    examples: list[LinkageExample]


class LimitsModel(Strict):
    velocity: float | list[float] | dict[str, float] = Field(
        description="joint velocity limit (units/s): scalar, per joint, or joint -> value (others unlimited)")
    acceleration: float | list[float] | dict[str, float] = Field(
        description="joint acceleration limit (units/s^2): scalar, per joint, or joint -> value (others unlimited)")
    torque: float | list[float] | dict[str, float] | None = Field(
        default=None, description="torque limit of the actuated joints: scalar, one per actuated joint, or joint -> value")


class ActiveLimit(BaseModel):
    limit: Literal["velocity", "acceleration", "torque"]
    joint: str
    first: int = Field(description="the run's first sample")
    last: int = Field(description="its last sample")


class MotorReport(BaseModel):
    joint: str
    peak_torque: float
    rms_torque: float = Field(description="over time")
    peak_power: float


class DynamicsReport(BaseModel):
    actuated: list[str] = Field(description="the joints with motors, in the order of the columns")
    torques: list[list[float | None]] = Field(description="K x actuated (null at singular samples)")
    power: list[list[float | None]] = Field(description="K x actuated, torque times joint rate")
    reactions: list[list[Point]] | None = Field(default=None, description="K x n x 2, the force at each pivot j exerted "
                                                "by link j-1 on link j (pivot 0: link n-1 on the base), when `include` asks")
    singular: list[int] = Field(description="samples where the actuated joints cannot drive the chain")
    least_norm: bool = Field(description="more than n - 3 motors: the least-norm torques")
    motors: list[MotorReport]
    active: list[ActiveLimit] = Field(default_factory=list, description="where each limit is active (at 99 % of it or "
                                                                         "more): runs of samples, the first 50")


class RefineRequest(Described):
    path: list[Config] | None = Field(default=None, description="a valid path (K x n link angles); or give start and goal")
    start: Configuration | None = None
    goal: Configuration | DrivenGoal | None = None
    knots: int = _refine_field("knots", "knots of the smoothing transcription (start and goal included)")
    max_step: float = max_step_field()
    strategy: Strategy = strategy_field()
    search_seconds: float = search_seconds_field()
    resolution: int | None = resolution_field()
    limits: LimitsModel | None = None
    time_limit_s: float = _refine_field("time_limit_s", "time limit of the refinement (seconds; capped by NBAR_REFINE_TIME_LIMIT_S)")
    solver: Literal[refine.SOLVERS] = Field(default=_REFINE.solver,  # type: ignore[valid-type]
                                            description="structured (Newton on the block structure), ipopt, or auto")
    model_config = ConfigDict(json_schema_extra={"examples": [{
        "lengths": EXAMPLE_LENGTHS, "start": EXAMPLE_START, "goal": EXAMPLE_GOAL, "knots": 64,
        "limits": {"velocity": 1.0, "acceleration": 2.0}}]})


class RefineResponse(DescribedAnswer):
    status: Literal[(*(s.value for s in refine.Status), "no_path")]  # type: ignore[valid-type]
    path: list[list[float]] | None
    times: list[float] | None
    velocities: list[list[float]] | None
    accelerations: list[list[float]] | None
    metrics: dict[str, float | int | str | bool]
    message: str
    clearance: ClearanceModel | None = Field(default=None, description="with obstacles and a path")
    dynamics: DynamicsReport | None = Field(default=None, description="a timed answer of a mechanism with inertia "
                                                                      "and actuated joints")


class LinkageDynamicsReport(DynamicsReport):
    """A linkage's dynamics: the single loop's fields, the inputs as `actuated` (a crank's torque, an
    actuator's or a slider input's force), and the pins of `reactions`."""

    reactions: list[list[Point]] | None = Field(default=None, description="K x pins x 2, the force on each pin's link at "
                                                                          "its joint, when `include` asks")
    pins: list[list[str]] | None = Field(default=None, description="[joint, link] of each column of `reactions`")


class LinkageRefineResponse(LinkagePlanResponse):
    """A linkage's refinement (api.md, "Linkages"): its plan, timed along the path itself."""

    status: Literal[(*(s.value for s in refine.Status), "no_path")] = Field(  # type: ignore[valid-type]
        description="optimal: one input, the motion is its circuit (nothing to smooth); fallback: two or more inputs, "
                    "the planned path not smoothed; untimed: limits given but no timing found (unit-duration times); "
                    "no_path")
    times: list[float] | None = Field(description="K seconds from the start (unit duration without `limits`)")
    velocities: list[list[float]] | None = Field(description="K x c, the coordinates' rates (units/s)")
    accelerations: list[list[float]] | None = Field(description="K x c (units/s^2)")
    metrics: dict[str, float | int | str | bool]
    message: str
    dynamics: LinkageDynamicsReport | None = Field(default=None, description="a timed answer of a linkage with inertia")


class PlotRequest(PlanRequest):
    refine: bool = Field(default=False, description="also refine and draw the refined trajectories")


class ExampleProblem(BaseModel):
    name: str
    description: str
    lengths: Lengths
    start: Config
    goal: Config


class Defaults(BaseModel):
    """The defaults of the request options (the viewer fills its inputs with them)."""

    max_step: float
    strategy: str
    strategies: list[str]
    knots: int
    time_limit_s: float

    @classmethod
    def current(cls) -> Defaults:
        return cls(max_step=planner.DEFAULT_MAX_STEP, strategy=planner.DEFAULT_STRATEGY,
                   strategies=list(planner.STRATEGIES), knots=_REFINE.knots, time_limit_s=_REFINE.time_limit_s)


class ExamplesResponse(BaseModel):
    presets: list[ExampleProblem]
    defaults: Defaults


class RandomProblem(BaseModel):
    family: str
    seed: int = Field(description="the seed used: the same query with it gives the same problem")
    lengths: Lengths
    start: Config
    goal: Config


class ErrorMessage(BaseModel):
    detail: str


class JobsReadiness(BaseModel):
    ready: bool = Field(description="whether jobs can be served now (with Redis: whether it answers)")
    backend: Literal["embedded", "redis"] | None = None
    detail: str | None = Field(default=None, description="why not")


class Readiness(BaseModel):
    """GET /readyz: 200 while the pool can serve, else 503 with `status` saying why."""

    status: Literal["ready", "starting", "shutting down", "recovering"]
    jobs: JobsReadiness


ItemOperation = Literal["plan", "refine", "topology"]


class PlanJob(Strict):
    operation: Literal["plan"]
    request: PlanRequest


class RefineJob(Strict):
    operation: Literal["refine"]
    request: RefineRequest


class TopologyJob(Strict):
    operation: Literal["topology"]
    request: TopologyRequest


class BatchRequest(Strict):
    operation: ItemOperation = Field(description="the endpoint of every item")
    items: list[dict[str, Any]] = Field(min_length=1, description="the endpoint's request bodies, validated as each runs")


class BatchJob(Strict):
    operation: Literal["batch"]
    request: BatchRequest


#: A `POST /v1/jobs` body (api.md, "Jobs"): one endpoint's request, or a batch of them.
JobSubmission = Annotated[PlanJob | RefineJob | TopologyJob | BatchJob, Field(discriminator="operation")]


class JobProgress(BaseModel):
    done: int = Field(description="items done")
    total: int = Field(description="items in all (1 for a single request)")
    stage: str = Field(description="queued, the operation or `items` while running, then the final status")


class JobView(BaseModel):
    """GET /v1/jobs/{id} (api.md, "Jobs"); times are ISO 8601 (UTC)."""

    id: str
    operation: Literal["plan", "refine", "topology", "batch"]
    status: Literal["queued", "running", "done", "failed", "cancelled"]
    progress: JobProgress
    created: str | None
    started: str | None
    finished: str | None
    error: dict[str, Any] | None = Field(description="a failed job's `status` and the body its endpoint would have answered")


class JobAccepted(BaseModel):
    id: str = Field(description="derived from the request: the same request gives the same job while it is kept")
    status: str
    url: str


class ErrorLocation(BaseModel):
    loc: list[str | int]
    msg: str
    type: str


class InvalidInput(BaseModel):
    detail: list[ErrorLocation] = Field(description="at most 20 errors (then one saying how many more), no input echoed")


class WorkLimit(BaseModel):
    detail: str
    limit: int = Field(description="the cap (samples for a path)")
    estimate: int = Field(description="how far the work had got when it stopped: a lower bound of what was needed")


class InternalError(BaseModel):
    detail: str
    request_id: str = Field(description="the request's X-Request-ID, also in the service's logs")


#: OpenAPI `responses` of a route (status -> model and description).
Responses = dict[int | str, dict[str, Any]]

ERRORS: Responses = {
    400: {"model": ErrorMessage, "description": "the body is not JSON"},
    401: {"model": ErrorMessage, "description": "missing or wrong API key (when NBAR_API_KEY is set)"},
    413: {"model": ErrorMessage | WorkLimit, "description": "request body, number of links or work past a cap"},
    422: {"model": InvalidInput, "description": "invalid input, located at the field at fault"},
    500: {"model": InternalError, "description": "an internal check failed (not the client's fault); quote the request id"},
    503: {"model": ErrorMessage, "description": "not admitted now: the expected wait past NBAR_MAX_WAIT_S, the queue "
                                                "or the connection limit full, or shutting down (see Retry-After)"},
    504: {"model": ErrorMessage, "description": "the request exceeded its time limit"},
}

#: The responses of an endpoint with exports (plan, refine): the errors, and its 200 in every format.
EXPORT_RESPONSES: Responses = {**ERRORS, 200: {"content": {"text/csv": {}, "application/x-npy": {}},
                                           "description": "the answer; CSV with ?format=csv, a .npy file with ?format=npy"}}


class Duration(BaseModel):
    sec: int
    nanosec: int


class TrajectoryPoint(BaseModel):
    positions: list[float]
    velocities: list[float]
    accelerations: list[float]
    effort: list[float] = Field(default_factory=list, description="the joints' motor torques (0 without a motor; empty "
                                                                   "without the mechanism's dynamics)")
    time_from_start: Duration


class JointTrajectory(BaseModel):
    """ROS trajectory_msgs/JointTrajectory shape (?format=joint_trajectory); positions are joint angles."""

    joint_names: list[str]
    points: list[TrajectoryPoint]
