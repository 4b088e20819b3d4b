"""The `nbar` console script: demo, plan FILE, refine FILE."""

from __future__ import annotations

import csv
import io
import json
import subprocess
import sys

import numpy as np
import pytest

from service.cli import main
from tests.truth import check_path


def test_demo_prints_answers_and_writes_figures_and_csv(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "six-bar 'connected'" in out and "six-bar 'two_components'" in out
    assert "[fast] path found" in out and "[paper] path found" in out and "[refine]" in out
    assert "NO PATH" in out and "different components" in out
    for name in ("six_bar_connected.png", "six_bar_two_components.png", "six_bar_connected.csv"):
        assert (tmp_path / name).stat().st_size > 1000 and f"wrote {tmp_path / name}" in out
    header = (tmp_path / "six_bar_connected.csv").read_text().splitlines()[0]
    assert header == "t," + ",".join(f"theta_{i}" for i in range(6))


def test_demo_rejects_a_bad_step(capsys, tmp_path):
    assert main(["demo", "--max-step", "7", "--out", str(tmp_path)]) == 2
    assert "`max_step` must be in [0.0001, 1] radians, got 7.0" in capsys.readouterr().err


def _problem(tmp_path, six_bars, **extra) -> str:
    p = six_bars["connected"]
    f = tmp_path / ("refine.json" if extra else "problem.json")
    f.write_text(json.dumps({"lengths": p.lengths.tolist(), "start": p.start.tolist(), "goal": p.goal.tolist(), **extra}))
    return str(f)


def test_plan_and_refine_files(tmp_path, six_bars, capsys):
    problem = _problem(tmp_path, six_bars)
    p = six_bars["connected"]
    assert main(["plan", problem]) == 0
    planned = json.loads(capsys.readouterr().out)
    check_path(p.lengths, p.start, p.goal, np.array(planned["path"]), 0.05)
    assert main(["refine", _problem(tmp_path, six_bars, knots=30), "--format", "csv", "-o", str(tmp_path / "out.csv")]) == 0
    rows = list(csv.reader(io.StringIO((tmp_path / "out.csv").read_text())))
    assert rows[0][0] == "t" and len(rows) > 10
    check_path(p.lengths, p.start, p.goal, np.array(rows[1:], dtype=float)[:, 1:], 0.05)


def test_npy_output_goes_to_a_file_only(tmp_path, six_bars, capsys):
    problem = _problem(tmp_path, six_bars)
    p = six_bars["connected"]
    with pytest.raises(SystemExit) as exc:
        main(["plan", problem, "--format", "npy"])
    assert exc.value.code == 2 and "--format npy writes a binary file: give --output FILE" in capsys.readouterr().err
    assert main(["plan", problem, "--format", "npy", "-o", str(tmp_path / "path.npy")]) == 0
    table = np.load(tmp_path / "path.npy", allow_pickle=False)
    check_path(p.lengths, p.start, p.goal, table[:, 1:], 0.05)


def test_bad_files_give_clear_errors(tmp_path, six_bars, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(SystemExit, match=r"bad.json is not a valid PlanRequest (?s:.)*Invalid JSON: key must be a string"):
        main(["plan", str(bad)])
    with pytest.raises(SystemExit, match=r"nbar: cannot read .*missing.json"):
        main(["plan", str(tmp_path / "missing.json")])
    problem = json.loads(open(_problem(tmp_path, six_bars)).read())
    problem["start"] = problem["start"][:4]
    (tmp_path / "short.json").write_text(json.dumps(problem))
    assert main(["plan", str(tmp_path / "short.json")]) == 2
    assert "expected `start` of shape (6,), got (4,)" in capsys.readouterr().err


def test_files_are_validated_like_requests(tmp_path, six_bars):
    # unknown keys used to pass silently; values out of range are refused before any work
    problem = json.loads(open(_problem(tmp_path, six_bars)).read())
    (tmp_path / "typo.json").write_text(json.dumps({**problem, "max_stepp": 0.01}))
    with pytest.raises(SystemExit, match=r"typo.json is not a valid PlanRequest (?s:.)*\n  max_stepp: Extra inputs are not permitted"):
        main(["plan", str(tmp_path / "typo.json")])
    (tmp_path / "knots.json").write_text(json.dumps({**problem, "knots": 1}))
    with pytest.raises(SystemExit, match=r"not a valid RefineRequest (?s:.)*\n  knots: Input should be greater than or equal to 3"):
        main(["refine", str(tmp_path / "knots.json")])


def test_console_script_runs(tmp_path):
    out = subprocess.run([sys.executable, "-m", "service.cli", "demo", "--out", str(tmp_path)],
                         capture_output=True, text=True, check=True)
    assert "NO PATH" in out.stdout


def test_a_mechanism_file_gives_the_python_apis_answer(tmp_path, capsys):
    """The same description through the command line and through `planner.Mechanism`."""
    import planner

    pivots = [[0, 0], [3, 0], [3.49, 1.94], [0.82, 0.57]]
    f, g = tmp_path / "four_bar.json", tmp_path / "four_bar_refine.json"
    body = {"mechanism": {"pivots": pivots, "joint_names": ["crank", "O2", "B", "A"]}, "units": "deg",
            "goal": {"joints": {"crank": -60}}, "include": ["joint_angles"]}
    f.write_text(json.dumps(body))
    g.write_text(json.dumps({**body, "limits": {"velocity": {"crank": 90}, "acceleration": 360}, "knots": 30}))
    assert main(["plan", str(f)]) == 0
    planned = json.loads(capsys.readouterr().out)
    mech = planner.Mechanism.from_pivots(pivots, ["crank", "O2", "B", "A"])
    same = mech.plan_to_joints(mech.start, {0: np.radians(-60.0)})
    assert np.allclose(np.radians(planned["path"]), same.path, atol=1e-12)
    assert planned["joint_names"] == ["crank", "O2", "B", "A"] and planned["units"] == "deg"
    assert main(["refine", str(g), "--format", "motor_csv", "--joint", "crank"]) == 0
    table = np.loadtxt(io.StringIO(capsys.readouterr().out), delimiter=",")
    assert table.shape[1] == 2 and table[-1, 1] == pytest.approx(-60.0, abs=1e-6)
    assert np.abs(np.diff(table[:, 1]) / np.diff(table[:, 0])).max() <= 90.0 * (1 + 1e-3)
    assert main(["plan", str(f), "--format", "motor_csv"]) == 2
    assert "a plan has no times" in capsys.readouterr().err


def test_batch_runs_here_with_one_line_per_item(tmp_path, six_bars, capsys):
    p = six_bars["connected"]
    body = {"lengths": p.lengths.tolist(), "start": p.start.tolist(), "goal": p.goal.tolist()}
    items = [body, {**body, "lengths": [1.0, 2.0]}, {**body, "max_step": 0.02}]
    f = tmp_path / "batch.jsonl"
    f.write_text("\n".join(json.dumps(x) for x in items) + "\n")
    assert main(["batch", str(f), "--workers", "1", "-o", str(tmp_path / "out.ndjson")]) == 0
    lines = [json.loads(x) for x in (tmp_path / "out.ndjson").read_text().splitlines()]
    assert [x["index"] for x in lines] == [0, 1, 2] and [x["status"] for x in lines] == [200, 422, 200]
    check_path(p.lengths, p.start, p.goal, np.array(lines[2]["answer"]["path"]), 0.02)
    assert "plan batch: 3/3 items (100 %)" in capsys.readouterr().err
