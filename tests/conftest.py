"""Shared fixtures: seeded generators and the canonical linkages."""

from __future__ import annotations

import numpy as np
import pytest

from planner.examples import fig1_six_bars, grashof_four_bar, non_grashof_four_bar


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture
def six_bars():
    return fig1_six_bars()


@pytest.fixture
def grashof():
    return grashof_four_bar()


@pytest.fixture
def non_grashof():
    return non_grashof_four_bar()
