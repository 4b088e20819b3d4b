"""Linkages given by joints and links (linkages.md; api.md, "Linkages"), against independent
oracles: positions against pylinkage's solver on the same mechanisms stepped on the same branch;
circuits and dead points against a pseudo-arclength tracer with no dyads (tests/linkage_truth.py);
dead points where the passive constraint Jacobian is singular; the path contract at every sample;
a hypothesis property that no path jumps a branch; and every malformed description's message."""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pylinkage.mechanism import fourbar, slider_crank
from pylinkage.mechanism.serialization import mechanism_from_dict, mechanism_to_dict

import planner
from planner.errors import ConfigurationError
from planner.linkages import LINKAGE_EXAMPLES, Construction, JointLinkage, circuits_of, linkage_example, pylinkage_watt_ii
from planner.linkages.circuits import all_signs
from planner.linkages.problem import LinkageProblem, model_of
from planner.mechanism import DriveError, MechanismError
from tests.linkage_truth import Bodies, check_linkage_path, trace, turning_points

EXAMPLES = sorted(LINKAGE_EXAMPLES)
#: NBAR_FULL=1: more seeded six-bars against the tracer, more hypothesis examples.
FULL = os.environ.get("NBAR_FULL") == "1"


# --- the description -------------------------------------------------------------------------


@pytest.mark.parametrize("name", EXAMPLES)
def test_each_example_reproduces_its_drawing(name):
    d = linkage_example(name)
    m = model_of(d)
    L = m.linkage
    assert L.mobility == len(d["inputs"])
    u = L.input_values(L.drawn[None])
    X, D = m.construction.positions(u)
    assert np.abs(X[0, :len(L.joints)] - L.drawn).max() <= 1e-12 * L.size
    assert (D > 0).all()


def _four_bar() -> dict:
    return linkage_example("four-bar")


@pytest.mark.parametrize("edit, field, match", [
    (lambda d: d["links"][1].update(joints=["A", "Q"]), "mechanism.links[1].joints", "unknown joint 'Q'"),
    (lambda d: d["links"][1].update(joints=["A"]), "mechanism.links[1].joints", "link 'coupler' has 1 joint"),
    (lambda d: d["joints"][3].update(slider={"guide": "ground", "axis": [0.0, 0.0]}), "mechanism.joints[3].slider.axis",
     "slider 'B' is zero"),
    (lambda d: d.update(inputs=[]), "mechanism.inputs", r"mobility 1 and needs 1 input, got 0; .* joints \['A', 'B'\] are left free"),
    (lambda d: d["inputs"].append({"name": "rock", "crank": "rocker", "at": "O4"}), "mechanism.inputs",
     "needs 1 input, got 2"),
    (lambda d: d["links"].append({"name": "extra", "joints": ["O2", "O4"]}), "mechanism.links", "redundant"),
    (lambda d: d["inputs"][0].update(crank="nothing"), "mechanism.inputs[0].crank", "must name a link"),
    (lambda d: d["joints"][2].update(name="O2"), "mechanism.joints[2].name", "is taken"),
])
def test_malformed_descriptions_name_their_field(edit, field, match):
    d = _four_bar()
    edit(d)
    with pytest.raises(MechanismError, match=match) as err:
        JointLinkage.of(d)
    assert err.value.field == field


def test_an_actuator_drawn_outside_its_stroke_does_not_close():
    d = _four_bar()
    d["inputs"] = [{"name": "cyl", "actuator": ["O2", "B"], "stroke": [0.5, 1.0]}]
    d["links"] = [lk for lk in d["links"] if lk["name"] != "coupler"] + [{"name": "coupler", "joints": ["A", "B"]}]
    with pytest.raises(MechanismError, match="outside its stroke.*does not close") as err:
        JointLinkage.of(d)
    assert err.value.field == "mechanism.inputs[0].stroke"


def test_a_triad_is_refused_naming_its_joints():
    """A Stephenson-type eight-bar whose remaining part is a triad: three links joined in a triangle
    of pins, each also pinned to a known body."""
    d = {"joints": [{"name": "G1", "at": [0, 0], "ground": True}, {"name": "G2", "at": [4, 0], "ground": True},
                    {"name": "G3", "at": [2, 4], "ground": True}, {"name": "A", "at": [1, 0.5]},
                    {"name": "P", "at": [1.5, 1.2]}, {"name": "Q", "at": [2.7, 1.2]}, {"name": "R", "at": [2.1, 2.3]}],
         "links": [{"name": "crank", "joints": ["G1", "A"]}, {"name": "t", "joints": ["P", "Q", "R"]},
                   {"name": "a", "joints": ["A", "P"]}, {"name": "b", "joints": ["G2", "Q"]}, {"name": "c", "joints": ["G3", "R"]}],
         "inputs": [{"name": "crank", "crank": "crank", "at": "G1"}]}
    with pytest.raises(MechanismError, match=r"joints \['P', 'Q', 'R'\].*triad"):
        Construction(JointLinkage.of(d))


def test_a_dyad_drawn_in_line_is_refused():
    d = _four_bar()
    A = np.array([1.5, 0.0])
    d["joints"][2]["at"] = A.tolist()
    d["joints"][3]["at"] = [4.0 + 3.0 * np.cos(0.3), 3.0 * np.sin(0.3)]
    B = np.array(d["joints"][3]["at"])
    # put A on the line O4-B extended so coupler and rocker are in line
    d["joints"][2]["at"] = (B + (B - np.array([4.0, 0.0])) * -(1.0 + 1e-13)).tolist()
    d["joints"][0]["at"] = (np.array(d["joints"][2]["at"]) + [-1.5, 0.0]).tolist()
    with pytest.raises(MechanismError, match=r"joints \['B'\] are left free \(links drawn in line, at a dead point"):
        Construction(JointLinkage.of(d))


# --- positions against pylinkage --------------------------------------------------------------


#: pylinkage's own mechanisms, built for a crank speed (radians per step)
PYLINKAGE = {"four-bar": lambda w: fourbar(1.0, 3.0, 3.0, 4.0, omega=w, initial_angle=0.3),
             "slider-crank": lambda w: slider_crank(1.0, 3.0, omega=w, initial_angle=0.3, slide_through=(0.0, 0.2)),
             "watt-ii": lambda w: mechanism_from_dict(pylinkage_watt_ii(w))}


@pytest.mark.parametrize("name", sorted(PYLINKAGE))
def test_positions_match_pylinkage_stepped_on_the_same_branch(name):
    mech = PYLINKAGE[name](0.05)
    data = mechanism_to_dict(mech)
    steps = np.array(list(mech.step(iterations=120)), dtype=float)  # pylinkage's own solve, step by step
    m = model_of({"pylinkage": data})
    L = m.linkage
    ids = [j["id"] for j in data["joints"]]
    order = [L.index(str(i)) for i in ids]
    crank = mech.links[[lk.id for lk in mech.links].index(L.inputs[0].link)]
    angles = crank.initial_angle + 0.05 * np.arange(1, 121)  # pylinkage turns by omega per step
    X, D = m.construction.positions(angles[:, None])
    assert (D > 0).all()
    assert np.abs(X[:, order] - steps).max() <= 1e-9 * L.size


# --- circuits against the tracer --------------------------------------------------------------


def _seeded_six_bar(rng: np.random.Generator) -> dict | None:
    """A Watt II or Stephenson III with random dimensions, drawn at a random crank angle, or None
    when it does not assemble there."""
    kind = rng.choice(["watt-ii", "stephenson-iii"])
    base = linkage_example(str(kind))
    at = {j["name"]: np.array(j["at"], float) for j in base["joints"]}
    moving = [j["name"] for j in base["joints"] if not j.get("ground")]
    for name in moving:
        at[name] = at[name] + rng.normal(0.0, 0.35, 2)
    d = {"joints": [{**j, "at": at[j["name"]].tolist()} for j in base["joints"]], "links": base["links"],
         "inputs": base["inputs"]}
    try:
        model = model_of(d)
    except MechanismError:
        return None
    return d if model.linkage.size < 50 else None


def _cases():
    rng = np.random.default_rng(31)
    # the tracer poses each link by two fixed joints (not the inverted slider-crank's slot), one input
    out = [(name, linkage_example(name)) for name in EXAMPLES
           if name != "inverted-slider-crank" and len(linkage_example(name)["inputs"]) == 1]
    found = 0
    while found < (8 if FULL else 3):
        d = _seeded_six_bar(rng)
        if d is not None:
            out.append((f"seeded-{found}", d))
            found += 1
    return out


CASES = _cases()


def _unit(d: dict, size: float) -> dict:
    """The description drawn at scale 1 / `size` (the tracer steps in units of the drawing's size)."""
    return {**d, "joints": [{**j, "at": (np.asarray(j["at"], float) / size).tolist()} for j in d["joints"]]}


def _tracer_components(d: dict, h: float):
    """The tracer's partition of seeds `(u, sign row)` into components, and the dead points it
    sees on each: seeds are every assembly at 12 crank angles (placed by the constructions, then
    checked and continued by the tracer alone)."""
    m = model_of(d)
    C = m.construction
    size = m.linkage.size
    bodies = Bodies(_unit(d, size))
    signs = all_signs(len(C.signed))
    seeds = []
    for u in np.linspace(-np.pi, np.pi, 12, endpoint=False) + 0.1:
        X, D = C.positions(np.full((signs.shape[0], 1), u), signs)
        for s in np.flatnonzero((D > 1e-6 * size ** 2).all(axis=1)):
            seeds.append((u, s, X[s, :len(m.linkage.joints)] / size))
    names = list(bodies.joints)
    index = [m.linkage.index(n) for n in names]
    component = [-1] * len(seeds)
    turns = []
    for i, (u, s, X) in enumerate(seeds):
        if component[i] >= 0:
            continue
        q = bodies.poses_of({n: X[m.linkage.index(n)] for n in names})
        assert np.abs(bodies.residual(q)).max() < 1e-9
        pts, us = trace(bodies, q, h=h)
        c = len(turns)
        turns.append(turning_points(us))
        for k, (_, _, Y) in enumerate(seeds):
            if np.abs(pts - Y[index][None]).max(axis=(1, 2)).min() < 2 * h:
                assert component[k] in (-1, c), "one seed on two traced curves"
                component[k] = c
    return m, seeds, component, turns


@pytest.mark.slow
@pytest.mark.parametrize("name, d", CASES, ids=[c[0] for c in CASES])
def test_circuits_match_the_tracer(name, d):
    m, seeds, component, turns = _tracer_components(d, h=0.02)
    circuits = m.circuits
    ours = [circuits.locate(u, all_signs(len(m.construction.signed))[s]).circuit for u, s, _ in seeds]
    # the same partition of the seeds
    pairs = {(a, b) for a, b in zip(component, ours)}
    assert len({a for a, _ in pairs}) == len(pairs) == len({b for _, b in pairs}), pairs
    # the same dead points on each circuit (the tracer's turning points, to its resolution)
    for tracer_c, our_c in pairs:
        dead = sorted(circuits.roots[e.root].value for a in circuits.arcs_of(our_c) for e in (a.ends or ()) if e.kind == "dead")
        seen = sorted(np.unique(np.round((turns[tracer_c] + np.pi) % (2 * np.pi) - np.pi, 3)))
        ours_wrapped = sorted(np.unique(np.round((np.array(dead) + np.pi) % (2 * np.pi) - np.pi, 3)))
        assert len(seen) == len(ours_wrapped), (seen, ours_wrapped)
        assert np.allclose(seen, ours_wrapped, atol=2e-3)


@pytest.mark.parametrize("name, d", CASES, ids=[c[0] for c in CASES])
def test_dead_points_are_where_the_passive_jacobian_is_singular(name, d):
    m = model_of(d)
    C, circuits = m.construction, m.circuits
    bodies = Bodies(d)
    names = list(bodies.joints)
    for root in circuits.roots:
        assert root.kind == "dead"
        assert root.hi - root.lo <= planner.contract.DEAD_POINT_RTOL * (circuits.hi - circuits.lo) * (1 + 1e-9)
        arc = next(a for a in circuits.arcs for e in (a.ends or ()) if e.root == circuits.roots.index(root))
        X, _ = C.positions(np.array([[root.value]]), np.array(arc.signs, float), root.step)
        q = bodies.poses_of({n: X[0, m.linkage.index(n)] for n in names})
        J = bodies.jacobian(q)
        s_dead = np.linalg.svd(J, compute_uv=False)
        # with the input held too (its row: the crank's angle), the passive Jacobian is square
        crank = bodies.index[d["inputs"][0]["crank"]]
        row = np.zeros(J.shape[1])
        row[3 * crank + 2] = 1.0
        s = np.linalg.svd(np.vstack([J, row]), compute_uv=False)
        assert s[-1] <= 1e-6 * s[0], (name, s[-1] / s[0], s_dead[-1])
    # away from them it is not
    X, _ = C.positions(C.linkage.input_values(C.linkage.drawn[None]))
    q = bodies.poses_of({n: X[0, m.linkage.index(n)] for n in names})
    crank = bodies.index[d["inputs"][0]["crank"]]
    row = np.zeros(3 * len(bodies.links))
    row[3 * crank + 2] = 1.0
    s = np.linalg.svd(np.vstack([bodies.jacobian(q), row]), compute_uv=False)
    assert s[-1] > 1e-4 * s[0]


# --- planning: the path contract --------------------------------------------------------------


@pytest.mark.parametrize("name", ["stephenson-iii", "jansen"])
def test_a_plan_through_dead_points_keeps_the_contract(name):
    d = linkage_example(name)
    m = model_of(d)
    circuits = m.circuits
    # a circuit of two arcs joined by dead points: from the middle of one to the middle of the other
    first, second = next(circuits.arcs_of(c) for c in range(circuits.count) if len(circuits.arcs_of(c)) == 2)
    ends = []
    for arc in (first, second):
        u = 0.5 * (arc.lo + arc.hi)
        ends.append({"inputs": {"crank": float(u)}, "signs": {s.joint: int(v) for s, v in zip(m.construction.signed, arc.signs)}})
    p = LinkageProblem.of({"mechanism": d, "start": ends[0], "goal": ends[1]})
    res = p.plan(0.05)
    assert res.exists and len(res.dead_points) == 1
    check_linkage_path(p, res, 0.05)
    X, _ = m.construction.positions(np.array([[0.5 * (second.lo + second.hi)]]), np.array(second.signs, float))
    assert np.abs(res.points[-1] - X[0]).max() <= 1e-9 * m.linkage.size


def test_different_circuits_answer_no_with_the_certificate():
    d = linkage_example("watt-ii")
    p = LinkageProblem.of({"mechanism": d, "goal": {"inputs": {"crank": 1.0}, "signs": {"D": -1}}})
    res = p.plan(0.05)
    assert not res.exists and res.path is None
    out = p.plan_dict(res)
    assert out["certificate"]["kind"] == "circuits"
    assert out["certificate"]["start"] != out["certificate"]["goal"]


def test_a_driven_goal_past_a_dead_point_names_it():
    d = linkage_example("stephenson-iii")
    with pytest.raises(DriveError, match=r"dead point crank = -0\.047.*joint 'D': links \['link5', 'output'\]") as err:
        LinkageProblem.of({"mechanism": d, "goal": {"joints": {"crank": -0.5}}}).plan(0.05)
    assert err.value.field == "goal"


def test_a_driven_goal_moves_the_input_monotonically():
    d = linkage_example("jansen")
    p = LinkageProblem.of({"mechanism": d, "units": "deg", "goal": {"joints": {"crank": -150}}})
    res = p.plan(0.02)
    u = res.path[:, 0]
    assert np.all(np.diff(u) > 0) or np.all(np.diff(u) < 0)
    assert np.isclose((u[-1] + np.pi) % (2 * np.pi) - np.pi, np.radians(-150))
    check_linkage_path(p, res, 0.02)


def test_a_configuration_that_does_not_close_is_refused():
    d = linkage_example("four-bar")
    moved = {j["name"]: j["at"] for j in d["joints"] if not j.get("ground")}
    moved["B"] = [moved["B"][0] + 0.1, moved["B"][1]]
    with pytest.raises(ConfigurationError, match="does not close") as err:
        LinkageProblem.of({"mechanism": d, "goal": {"positions": moved}})
    assert err.value.field == "goal.positions"


def test_the_four_bar_as_joints_or_as_pivots_gets_the_same_answer():
    """The same four-bar: the complete planner of the paper (pivots) and the circuits (joints)
    agree on every start and goal tried."""
    d = linkage_example("four-bar")
    at = {j["name"]: np.array(j["at"]) for j in d["joints"]}
    m = model_of(d)
    for u in np.linspace(-3, 3, 7):
        for sign in (1, -1):
            X, D = m.construction.positions(np.array([[u]]), np.array([sign], float))
            if (D < 0).any():
                continue
            P = {n: X[0, m.linkage.index(n)] for n in at}
            joints_form = LinkageProblem.of({"mechanism": d, "goal": {"positions": {n: P[n].tolist() for n in ("A", "B")}}})
            ours = joints_form.plan(0.05)
            pivots = [at["O2"], at["O4"], at["B"], at["A"]]
            mech = planner.Mechanism.from_pivots([p.tolist() for p in pivots])
            goal = mech.configuration_of({"pivots": [at["O2"].tolist(), at["O4"].tolist(), P["B"].tolist(), P["A"].tolist()]},
                                         "goal", float(mech.start[0]), 1.0, True)
            theirs = mech.plan(mech.start, goal, 0.05, "fast", None)
            assert ours.exists == theirs.exists, (u, sign)


# --- no path jumps a branch (hypothesis) ------------------------------------------------------


@pytest.mark.slow
@settings(max_examples=40 if FULL else 5, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), fraction=st.floats(0.05, 0.95))
def test_no_path_jumps_a_branch(seed, fraction):
    """Every sample of a plan lies on the start's circuit as the tracer follows it."""
    rng = np.random.default_rng(seed)
    d = None
    while d is None:
        d = _seeded_six_bar(rng)
    m = model_of(d)
    circuits = m.circuits
    start = LinkageProblem.of({"mechanism": d, "goal": {"joints": {"crank": 0.0}}}).start
    arc_s = circuits.locate(start.u, np.array(start.signs))
    arcs = circuits.arcs_of(arc_s.circuit)
    arc = arcs[int(rng.integers(len(arcs)))]
    u = arc.lo + fraction * (arc.hi - arc.lo) if not arc.full_turn else -np.pi + 2 * np.pi * fraction
    signs = {s.joint: int(v) for s, v in zip(m.construction.signed, arc.signs)}
    p = LinkageProblem.of({"mechanism": d, "goal": {"inputs": {"crank": float(u)}, "signs": signs}})
    res = p.plan(0.05)
    assert res.exists
    check_linkage_path(p, res, 0.05)
    size = m.linkage.size
    bodies = Bodies(_unit(d, size))
    names = list(bodies.joints)
    index = [m.linkage.index(n) for n in names]
    q = bodies.poses_of({n: res.points[0, m.linkage.index(n)] / size for n in names})
    h = 0.01
    pts, _ = trace(bodies, q, h=h)
    X = res.points[:, index] / size
    gap = np.array([np.abs(pts - x[None]).max(axis=(1, 2)).min() for x in X])
    assert gap.max() <= 2 * h, "a sample off the start's traced circuit: a branch jump"


def test_circuits_are_cached_per_mechanism():
    d = linkage_example("klann")
    first = model_of(d)
    assert model_of(d) is first
    assert model_of(linkage_example("watt-i")) is not first


def test_circuits_of_a_construction_are_certified_to_the_resolution():
    m = model_of(linkage_example("jansen"))
    c = circuits_of(m.construction)
    assert c.count == m.circuits.count
    widths = [r.hi - r.lo for r in c.roots]
    assert widths and max(widths) <= 1e-9 * (c.hi - c.lo) * (1 + 1e-9)


def _parallelogram() -> dict:
    """Ground 4, crank 2, coupler 4, rocker 2: flat at crank angles 0 and pi, where its
    parallelogram and anti-parallelogram branches cross (a double root)."""
    t = 1.0
    return {"joints": [{"name": "O2", "at": [0, 0], "ground": True}, {"name": "O4", "at": [4, 0], "ground": True},
                       {"name": "A", "at": [2 * np.cos(t), 2 * np.sin(t)]}, {"name": "B", "at": [4 + 2 * np.cos(t), 2 * np.sin(t)]}],
            "links": [{"name": "crank", "joints": ["O2", "A"]}, {"name": "coupler", "joints": ["A", "B"]},
                      {"name": "rocker", "joints": ["O4", "B"]}],
            "inputs": [{"name": "crank", "crank": "crank", "at": "O2"}],
            "coupler_points": [{"name": "mid", "link": "coupler", "along": 0.5, "normal": 0.25}]}


def test_a_parallelogram_reports_change_points_and_a_plan_through_one_lists_it():
    d = _parallelogram()
    m = model_of(d)
    c = m.circuits
    assert c.count == 1  # the two branches meet where it is flat (planner-math: one component)
    changes = sorted(r.value for r in c.roots if r.kind == "change")
    assert len(changes) == 2 and not [r for r in c.roots if r.kind == "dead"]
    assert np.allclose(changes, [0.0, np.pi], atol=1e-6)
    topo = LinkageProblem.of({"mechanism": d, "goal": {"joints": {"crank": 0.0}}}).topology([])
    assert [p["joint"] for p in topo["change_points"]] == ["B", "B"]
    # from the parallelogram at +1 rad to the anti-parallelogram at -1 rad: through the flat change point
    p = LinkageProblem.of({"mechanism": d, "include": ["coupler_points"],
                           "goal": {"inputs": {"crank": -1.0}, "signs": {"B": -int(m.construction.drawn_signs[0])}}})
    res = p.plan(0.05)
    assert res.exists and len(res.change_points) == 1 and not res.dead_points
    check_linkage_path(p, res, 0.05)
    out = p.plan_dict(res)
    mid = out["coupler_points"]["mid"]
    A, B = res.points[:, m.linkage.index("A")], res.points[:, m.linkage.index("B")]
    v = B - A
    assert np.allclose(mid, A + 0.5 * v + 0.25 * np.stack([-v[:, 1], v[:, 0]], axis=1))


def _ladder(dyads: int) -> dict:
    """A crank and `dyads` RRR dyads in series, each from the last joint and a ground pin of its own."""
    joints = [{"name": "O", "at": [0.0, 0.0], "ground": True}, {"name": "J0", "at": [1.0, 0.2]}]
    links = [{"name": "crank", "joints": ["O", "J0"]}]
    for k in range(1, dyads + 1):
        g = [3.0 * k, -2.0]
        joints += [{"name": f"G{k}", "at": g, "ground": True}, {"name": f"J{k}", "at": [3.0 * k - 0.5, 1.0 + 0.1 * k]}]
        links += [{"name": f"a{k}", "joints": [f"J{k - 1}", f"J{k}"]}, {"name": f"b{k}", "joints": [f"G{k}", f"J{k}"]}]
    return {"joints": joints, "links": links, "inputs": [{"name": "crank", "crank": "crank", "at": "O"}]}


def test_the_work_of_many_dyads_is_bounded_before_it_starts():
    construction = Construction(JointLinkage.of(_ladder(10)))  # ten two-solution steps: its positions are fine
    with pytest.raises(MechanismError, match="10 two-solution steps give 1024 assemblies, more than the circuits' work"):
        circuits_of(construction)
    with pytest.raises(MechanismError, match="11 two-solution steps, more than the 10"):
        Construction(JointLinkage.of(_ladder(11)))


@pytest.mark.parametrize("name", ["jansen", "klann", "watt-ii"])
def test_centred_enclosures_hold_every_value_and_are_no_wider(name, rng):
    """Each step's mean-value tightening keeps the enclosures sound: every discriminant sampled
    inside a piece lies in its centred enclosure, which is never wider than the plain one."""
    construction = Construction(JointLinkage.of(linkage_example(name)))
    signs = np.array([construction.drawn_signs])
    lo = rng.uniform(-np.pi, np.pi, 64)
    hi = lo + rng.uniform(1e-4, 0.3, 64)
    plain = construction.boxes(lo, hi, signs)
    centred = construction.boxes(lo, hi, signs, centred=True)
    t = rng.uniform(0.0, 1.0, (16, 1))
    u = (lo + t * (hi - lo)).reshape(-1, 1)
    _, D = construction.positions(u, construction.drawn_signs)
    D = D.reshape(16, 64, -1)
    for k, (p, c) in enumerate(zip(plain, centred, strict=True)):
        assert np.all(c.lo <= p.hi) and np.all(c.hi >= p.lo)
        width_p, width_c = p.hi - p.lo, c.hi - c.lo
        assert np.all(np.nan_to_num(width_c, nan=np.inf) <= np.nan_to_num(width_p, nan=np.inf) * (1 + 1e-12))
        feasible = (D >= 0).all(axis=-1)  # where every step closes, the floats are the discriminants
        inside = (D[..., k] >= c.lo[0] - 1e-12 * np.abs(D[..., k])) & (D[..., k] <= c.hi[0] + 1e-12 * np.abs(D[..., k]))
        assert inside[feasible].all()


def test_a_chain_of_four_dyads_certifies_with_centred_enclosures():
    construction = Construction(JointLinkage.of(_ladder(4)))
    circuits = circuits_of(construction)
    assert circuits.count >= 1 and all(a.full_turn for a in circuits.arcs)


# --- PRP and RPP dyads: a link sliding on two shoes ------------------------------------------


def _shaper(radius: float) -> dict:
    """Whitworth's quick return with the crank `radius` about O1 = (0, 1) and the rocker about the
    origin: the rocker swings (radius < 1) or turns fully (radius > 1), its slot passing level then."""
    O1 = np.array([0.0, 1.0])
    C = O1 + radius * np.array([np.cos(0.5), np.sin(0.5)])
    axis = C / np.hypot(*C)
    F = axis * (2.0 / axis[1])

    def slider(name, at, guide, ax):
        return {"name": name, "at": [float(at[0]), float(at[1])], "slider": {"guide": guide, "axis": [float(ax[0]), float(ax[1])]}}

    return {"joints": [{"name": "O1", "at": O1.tolist(), "ground": True}, {"name": "O2", "at": [0.0, 0.0], "ground": True},
                       slider("C", C, "rocker", axis), {"name": "T", "at": (2.2 * axis).tolist()}, slider("F", F, "rocker", axis),
                       slider("E1", [F[0] - 0.6, 2.0], "ground", [1, 0]), slider("E2", [F[0] + 0.6, 2.0], "ground", [1, 0])],
            "links": [{"name": "crank", "joints": ["O1", "C"]}, {"name": "rocker", "joints": ["O2", "T", "C", "F"]},
                      {"name": "ram", "joints": ["E1", "E2", "F"]}],
            "inputs": [{"name": "crank", "crank": "crank", "at": "O1"}]}


def test_a_scotch_yoke_slides_as_the_crank_s_cosine_on_one_circuit():
    """RPP: the yoke's shoes on the ground's track, the crank's pin in the yoke's upright slot."""
    d = linkage_example("scotch-yoke")
    m = model_of(d)
    L, C = m.linkage, m.construction
    assert [s.kind for s in C.steps if s.kind in ("pp", "translate")] == ["pp", "translate"] and not C.signed
    u = np.linspace(-np.pi, np.pi, 721)[:, None]
    X, _ = C.positions(u)
    drawn = L.drawn[L.index("D1"), 0] - L.drawn[L.index("C"), 0]
    for shoe in ("D1", "D2"):
        x0 = L.drawn[L.index(shoe), 0] - L.drawn[L.index("C"), 0]
        assert np.abs(X[:, L.index(shoe), 0] - (x0 + np.cos(u[:, 0]))).max() <= 1e-12
        assert np.abs(X[:, L.index(shoe), 1]).max() <= 1e-15
    assert drawn == pytest.approx(1.5)
    bodies = Bodies(d)
    for x in X[::40]:
        assert np.abs(bodies.residual(bodies.poses_of({n: x[L.index(n)] for n in bodies.joints}))).max() <= 1e-12
    circuits = m.circuits
    assert circuits.count == 1 and circuits.arcs[0].full_turn and not circuits.roots


def test_a_crank_shaper_returns_twice_as_fast_as_it_cuts():
    """PRP: the ram's shoes on the ground's track, its pin F in the rocker's slot. With the crank
    half the pivots' distance the rocker swings 30 degrees each side, the ram's x is
    cos u / (1 + sin u / 2) (F at height 2 on the rocker's line through the crank's pin), and the
    cutting stroke takes 240 degrees of the crank, the return 120."""
    d = linkage_example("crank-shaper")
    m = model_of(d)
    L, C = m.linkage, m.construction
    assert [s.kind for s in C.steps if s.kind in ("pp", "translate", "rpr")] == ["rpr", "pp", "translate"]
    u = np.linspace(-np.pi, np.pi, 3601)[:, None]
    for sg in ([1.0], [-1.0]):
        X, D = C.positions(u, np.array(sg))
        assert (D > 0).all()
        x = X[:, L.index("F"), 0]
        assert np.abs(x - np.cos(u[:, 0]) / (1 + 0.5 * np.sin(u[:, 0]))).max() <= 1e-12
        assert np.abs(X[:, [L.index("E1"), L.index("E2"), L.index("F")], 1] - 2.0).max() <= 1e-14
    rising = np.diff(x) > 0
    assert np.degrees(np.count_nonzero(rising) * (u[1, 0] - u[0, 0])) == pytest.approx(120, abs=0.2)
    circuits = m.circuits
    assert circuits.count == 2 and all(a.full_turn for a in circuits.arcs) and not circuits.roots


def test_a_shaper_whose_rocker_turns_level_is_refused_unless_its_crank_is_limited():
    with pytest.raises(MechanismError, match=r"link 'ram' slides along 'ground' and joint 'F' in a slot that can turn "
                                             r"parallel to that track \(near input -(0\.7|2\.4)"):
        model_of(_shaper(1.5)).circuits
    d = {**_shaper(1.5), "joint_limits": {"crank": [0.0, 3.0]}}  # the rocker's slot is level at -0.73 and -2.41
    circuits = model_of(d).circuits
    assert circuits.count == 2 and not circuits.roots
    p = LinkageProblem.of({"mechanism": d, "goal": {"joints": {"crank": 2.5}}})
    res = p.plan(0.02)
    check_linkage_path(p, res, 0.02)
    x = res.points[:, p.linkage.index("F"), 0]
    c = res.points[:, p.linkage.index("C")]
    assert np.abs(x - 2 * c[:, 0] / c[:, 1]).max() <= 1e-12


def test_shoes_in_a_track_parallel_to_the_second_slot_are_refused_as_left_free():
    d = linkage_example("scotch-yoke")
    d["joints"][1]["slider"]["axis"] = [1.0, 0.0]  # the yoke's slot along its own track: nothing holds the yoke
    with pytest.raises(MechanismError, match=r"the inputs \['crank'\] do not fix the linkage at its drawn assembly; the "
                                             r"joints \['D1', 'D2'\] are left free") as err:
        model_of(d)
    assert err.value.field == "mechanism.inputs"


def test_two_inputs_with_a_shaper_s_turning_slot_are_refused_by_the_grid():
    d = _shaper(0.5)
    d["joints"] += [{"name": "A", "at": [3.0, 0.0], "ground": True}, {"name": "B", "at": [3.0, 1.0]}]
    d["links"] += [{"name": "arm", "joints": ["A", "B"]}]
    d["inputs"] += [{"name": "arm", "crank": "arm", "at": "A"}]
    p = LinkageProblem.of({"mechanism": d, "goal": {"joints": {"crank": 1.0, "arm": 2.0}}})
    with pytest.raises(MechanismError, match=r"with two or more inputs nbar plans such a PRP dyad only when both slots "
                                             r"are on one body"):
        p.plan(0.05)
