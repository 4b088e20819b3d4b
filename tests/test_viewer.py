"""The viewer's server side in-process: the page and its files (offline: no outside URL), the
presets and the random problems it offers (the wheel: tests/test_shipped.py)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from planner import OptionError
from planner.examples import PRESETS, preset
from service.http.app import create_app
from service.settings import Settings
from tests.live_server import ROOT
from tests.strict import StrictClient
from tests.truth import long_three, residuals, truth_exists

STATIC = ROOT / "service" / "static"


@pytest.fixture(scope="module")
def client():
    with StrictClient(create_app(Settings(workers=1, queue=4, max_links=2000))) as c:
        yield c


def test_page_and_its_files_are_served_and_need_nothing_from_outside(client):
    r = client.get("/")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    page = r.text
    assert 'src="static/viewer.js"' in page and 'href="static/viewer.css"' in page
    assert 'type="module"' in page  # viewer.js imports its sibling modules
    kinds = {".js": "javascript", ".css": "text/css", ".html": "text/html"}
    for path in STATIC.iterdir():
        f = client.get(f"/static/{path.name}")
        assert f.status_code == 200 and kinds[path.suffix] in f.headers["content-type"]
        text = path.read_text()
        assert not re.search(r"https?://", text), f"{path.name} refers to an outside URL"
    assert "/" not in client.get("/openapi.json").json()["paths"]


def test_presets_are_the_issue_list_close_and_have_the_stated_answers(client):
    presets = client.get("/v1/examples").json()["presets"]
    assert [p["name"] for p in presets] == list(PRESETS)
    sizes = {p["name"]: len(p["lengths"]) for p in presets}
    assert sizes == {"fig1_connected": 6, "fig1_two_components": 6, "grashof": 4, "non_grashof": 4,
                     "twenty_bar": 20, "fifty_bar_three_long": 50}
    exists = {}
    for p in presets:
        L = np.array(p["lengths"])
        assert residuals(L, np.array([p["start"], p["goal"]])).max() < 1e-12
        assert p["start"][0] == p["goal"][0]
        exists[p["name"]] = truth_exists(L, p["start"], p["goal"])
    assert exists == {"fig1_connected": True, "fig1_two_components": False, "grashof": True, "non_grashof": True,
                      "twenty_bar": True, "fifty_bar_three_long": True}
    fifty = next(p for p in presets if p["name"] == "fifty_bar_three_long")
    assert long_three(fifty["lengths"]) is not None


def test_an_unknown_preset_is_refused_by_name():
    with pytest.raises(OptionError, match=r"`name` must be one of \('fig1_connected', .*\), got 'spiral'"):
        preset("spiral")


def test_random_problem_is_reproducible_by_its_seed(client):
    first = client.get("/v1/random", params={"n": 30, "family": "three_long"}).json()
    again = client.get("/v1/random", params={"n": 30, "family": "three_long", "seed": first["seed"]}).json()
    assert again == first and first["family"] == "three_long" and len(first["lengths"]) == 30
    L = np.array(first["lengths"])
    assert long_three(L) is not None
    assert residuals(L, np.array([first["start"], first["goal"]])).max() < 1e-9


@pytest.mark.parametrize("params, status, loc, message", [
    ({"n": 2}, 422, ["query", "n"], "greater than or equal to 3"),
    ({"n": 5000}, 413, None, r"`lengths` has 5000 links, more than the 2000 allowed"),
    ({"family": "spiral"}, 422, ["query", "family"], "Input should be 'uniform'"),
    ({"n": 6, "family": "grashof"}, 422, ["query", "n"], r"`n` = 6 does not fit family 'grashof'"),
    ({"seed": -1}, 422, ["query", "seed"], "greater than or equal to 0"),
])
def test_random_problem_errors_name_the_parameter(client, params, status, loc, message):
    r = client.get("/v1/random", params=params)
    assert r.status_code == status
    detail = r.json()["detail"]
    if loc is None:
        assert re.search(message, detail)
    else:
        assert detail[0]["loc"] == loc and re.search(message, detail[0]["msg"])
