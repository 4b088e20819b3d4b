"""Dynamics of the single loop: mass properties and loads (`Inertia`), the actuated joints, and
the inverse dynamics along a timed motion (`inverse_dynamics` -> `Dynamics`: the motors' torques
and power, every pivot's reaction; `motor_summary`, each motor's peak and RMS). The method is in
`planner.dynamics.inverse`; a linkage's dynamics are in `planner.linkages.dynamics`.
"""

from .inverse import (
    SINGULAR_CONDITION,
    Dynamics,
    DynamicsError,
    Inertia,
    PointForce,
    actuated_joints,
    inverse_dynamics,
    motor_summary,
)

__all__ = ["SINGULAR_CONDITION", "Dynamics", "DynamicsError", "Inertia", "PointForce", "actuated_joints", "inverse_dynamics",
           "motor_summary"]
