"""The `nbar` console script."""

from __future__ import annotations

import subprocess
import sys

from service.cli import main


def test_demo_prints_both_answers(capsys):
    assert main(["demo"]) == 0
    out = capsys.readouterr().out
    assert "six-bar 'connected'" in out and "six-bar 'two_components'" in out
    assert "[fast] path found" in out and "[paper] path found" in out
    assert "NO PATH" in out and "different components" in out
    assert "accordion" in out and "four_bar" in out


def test_demo_rejects_a_bad_step(capsys):
    assert main(["demo", "--max-step", "7"]) == 2
    assert "`max_step` must be in [0.0001, 1] radians, got 7.0" in capsys.readouterr().err


def test_console_script_runs():
    out = subprocess.run([sys.executable, "-m", "service.cli", "demo"], capture_output=True, text=True, check=True)
    assert "NO PATH" in out.stdout
