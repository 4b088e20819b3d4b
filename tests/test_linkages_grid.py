"""Linkages driven by two or more inputs (linkages.md section 4): the certified grid over the
inputs, against geometry worked out here. The two-cylinder arm's stick dyad toggles where the
stick cylinder is as long as its two arms together, inside its stroke, so flipping it is
reachable through that dead point; the boom dyad's toggles lie outside the boom cylinder's
stroke, so no motion flips it and the answer is `exists: null` with the resolution guarantee."""

from __future__ import annotations

import numpy as np
import pytest

from planner.linkages import linkage_example
from planner.linkages.problem import LinkageProblem, model_of
from planner.mechanism import DriveError
from service.http.app import create_app
from service.settings import Settings
from tests.linkage_truth import check_linkage_path
from tests.strict import StrictClient

ARM = linkage_example("two-cylinder-arm")
AT = {j["name"]: np.array(j["at"], float) for j in ARM["joints"]}
DRAWN = {"boom_cylinder": float(np.hypot(*(AT["Q"] - AT["P"]))), "stick_cylinder": float(np.hypot(*(AT["T"] - AT["R"])))}


def _arm_goal(signs: dict | str = "start", **values: float) -> dict:
    return {"inputs": {**DRAWN, **values}, "signs": signs}


def test_two_inputs_plan_over_the_certified_grid_and_keep_the_contract():
    p = LinkageProblem.of({"mechanism": ARM, "goal": _arm_goal(boom_cylinder=1.3 * DRAWN["boom_cylinder"],
                                                               stick_cylinder=0.8 * DRAWN["stick_cylinder"])})
    res = p.plan(0.05)
    assert res.exists is True and not res.dead_points
    check_linkage_path(p, res, 0.05)
    assert res.stats["searched"]["guarantee"] == "resolution" and res.stats["searched"]["method"] == "grid"
    assert np.allclose(res.path[-1, :2], [1.3 * DRAWN["boom_cylinder"], 0.8 * DRAWN["stick_cylinder"]])


def test_flipping_the_stick_passes_its_dead_point_where_the_links_line_up():
    m = model_of(ARM)
    T = m.construction.drawn_signs[[s.joint for s in m.construction.signed].index("T")]
    p = LinkageProblem.of({"mechanism": ARM, "goal": _arm_goal({"T": -int(T)})})
    res = p.plan(0.05)
    assert res.exists is True
    [dead] = res.dead_points
    assert dead["joint"] == "T"
    check_linkage_path(p, res, 0.05)
    X = res.points[dead["sample"]]
    R, K, Tp = (X[m.linkage.index(n)] for n in ("R", "K", "T"))
    # in line: the cylinder R-T is as long as R-K and K-T together (the toggle), as drawn lengths say
    toggle = np.hypot(*(AT["K"] - AT["R"])) + np.hypot(*(AT["T"] - AT["K"]))
    assert np.hypot(*(Tp - R)) == pytest.approx(toggle, rel=1e-9)
    assert np.hypot(*(Tp - R)) == pytest.approx(np.hypot(*(K - R)) + np.hypot(*(Tp - K)), rel=1e-12)


def test_flipping_the_boom_is_no_motion_at_the_grid_resolution():
    stroke = [i["stroke"] for i in ARM["inputs"] if i["name"] == "boom_cylinder"][0]
    arms = np.hypot(*(AT["P"] - AT["O"])), np.hypot(*(AT["Q"] - AT["O"]))
    assert not stroke[0] <= abs(arms[0] - arms[1]) <= stroke[1] and not stroke[0] <= sum(arms) <= stroke[1]
    m = model_of(ARM)
    Q = m.construction.drawn_signs[[s.joint for s in m.construction.signed].index("Q")]
    p = LinkageProblem.of({"mechanism": ARM, "goal": _arm_goal({"Q": -int(Q)})})
    res = p.plan(0.05)
    assert res.exists is None and res.path is None
    assert res.stats["searched"]["guarantee"] == "resolution"
    assert "no motion" in res.reason


def test_driving_both_inputs_straight_stops_at_the_stick_toggle():
    p = LinkageProblem.of({"mechanism": ARM, "goal": {"joints": {"boom_cylinder": DRAWN["boom_cylinder"] * 1.1,
                                                                 "stick_cylinder": DRAWN["stick_cylinder"] * 0.9}}})
    res = p.plan(0.05)
    assert np.all(np.diff(res.path[:, 0]) > 0) and np.all(np.diff(res.path[:, 1]) < 0)
    check_linkage_path(p, res, 0.05)
    with pytest.raises(DriveError, match=r"joint 'T' \(links \['stick_cylinder', 'stick'\]\) at or past a dead point") as err:
        LinkageProblem.of({"mechanism": ARM, "goal": {"joints": {"boom_cylinder": DRAWN["boom_cylinder"],
                                                                 "stick_cylinder": 1.7}}}).plan(0.05)
    assert err.value.field == "goal"


def test_a_driven_goal_names_every_input():
    with pytest.raises(Exception, match=r"gives every input's value.*'boom_cylinder', 'stick_cylinder'"):
        LinkageProblem.of({"mechanism": ARM, "goal": {"joints": {"boom_cylinder": 1.0}}})


def test_two_inputs_over_http():
    with StrictClient(create_app(Settings(workers=1))) as c:
        r = c.post("/v1/plan", json={"mechanism": ARM, "goal": _arm_goal(stick_cylinder=0.9 * DRAWN["stick_cylinder"])})
        assert r.status_code == 200, r.text
        out = r.json()
        assert out["exists"] is True and out["searched"]["guarantee"] == "resolution"
        assert out["coordinates"][:2] == ["boom_cylinder", "stick_cylinder"]
        r = c.post("/v1/topology", json={"mechanism": ARM, "configurations": [_arm_goal()]})
        assert r.status_code == 200 and r.json()["mobility"] == 2 and r.json()["configurations"][0]["valid"] is True
