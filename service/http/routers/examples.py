"""GET /v1/examples (the canonical presets and the request defaults), GET /v1/mechanisms/examples
(named linkages given by joints and links) and GET /v1/random (a seeded random problem)."""

from __future__ import annotations

import secrets
from typing import Annotated, Literal

import numpy as np
from fastapi import APIRouter, Query

from planner.examples import PRESETS, preset
from planner.linkages import LINKAGE_EXAMPLES, linkage_example
from planner.random import FAMILIES, random_problem
from service.caps import Caps
from service.http.deps import SettingsDep
from service.models import ERRORS, Defaults, ExampleProblem, ExamplesResponse, LinkageExamplesResponse, RandomProblem

router = APIRouter(prefix="/v1", tags=["examples"])

Family = Literal[tuple(FAMILIES)]  # type: ignore[valid-type]


@router.get("/examples", response_model=ExamplesResponse, responses={401: ERRORS[401]})
def examples() -> dict:
    out = []
    for name, description in PRESETS.items():
        p = preset(name)
        out.append(ExampleProblem(name=name, description=description, lengths=p.lengths.tolist(),
                                  start=p.start.tolist(), goal=p.goal.tolist()))
    return {"presets": out, "defaults": Defaults.current()}


@router.get("/mechanisms/examples", response_model=LinkageExamplesResponse, responses={401: ERRORS[401]})
def mechanism_examples() -> dict:
    """Named, dimensioned linkages: slider-crank, inverted slider-crank, a four-bar, Watt I and II,
    Stephenson III, Jansen's and Klann's legs."""
    return {"examples": [{"name": name, "description": text, "mechanism": linkage_example(name)}
                         for name, (text, _) in LINKAGE_EXAMPLES.items()]}


@router.get("/random", response_model=RandomProblem, responses={k: ERRORS[k] for k in (401, 413, 422)})
def random(settings: SettingsDep,
           n: Annotated[int, Query(ge=3, description="number of links")] = 8,
           family: Annotated[Family, Query(description="length family (planner.random.FAMILIES)")] = "uniform",  # type: ignore[valid-type]
           seed: Annotated[int | None, Query(ge=0, lt=2**63, description="seed; drawn and returned when absent")] = None) -> dict:
    Caps.of(settings).links(n)
    seed = secrets.randbits(32) if seed is None else seed
    p = random_problem(n, family, np.random.default_rng(seed))
    return {"family": family, "seed": seed, "lengths": p.lengths.tolist(), "start": p.start.tolist(), "goal": p.goal.tolist()}
