"""POST /v1/topology: kind, long links, components, dimension, and checks of configurations."""

from __future__ import annotations

from fastapi import APIRouter

import planner

from ..deps import SettingsDep
from ..models import ERRORS, TopologyRequest, TopologyResponse
from ._run import check_size

router = APIRouter(prefix="/v1", tags=["topology"])


@router.post("/topology", response_model=TopologyResponse, responses={k: ERRORS[k] for k in (400, 401, 413)})
def topology(req: TopologyRequest, settings: SettingsDep) -> dict:
    check_size(len(req.lengths), settings)
    linkage = planner.Linkage(req.lengths)
    topo = linkage.topology
    reports = []
    for k, theta in enumerate(req.configurations or []):
        if len(theta) != linkage.n:
            raise planner.ConfigurationError(
                f"expected `configurations[{k}]` of shape ({linkage.n},), got ({len(theta)},)", "configurations")
        residual = float(linkage.residual(theta))
        valid = residual <= planner.INPUT_CLOSURE_TOL and topo.kind != "empty"
        reports.append({"valid": valid, "residual": residual, "component": int(linkage.components(theta)) if valid else 0})
    return {"kind": topo.kind, "long_links": list(topo.long_links), "components": topo.components,
            "dimension": topo.dimension, "note": topo.note, "configurations": reports}
