"""Linkages with many loops and sliders (api.md, "Linkages"; linkages.md): the description as a
validated value object (`JointLinkage`), its positions one construction at a time
(`Construction`), for one input its certified circuits, branches and dead points
(`circuits_of`), and a whole request resolved, planned and answered (`LinkageProblem`).
"""

from .circuits import Arc, Circuits, End, Root, circuits_of
from .construct import Construction, Step
from .examples import LINKAGE_EXAMPLES, linkage_example, pylinkage_watt_ii
from .model import GROUND, Input, Joint, JointLinkage, Link, LinkCouplerPoint
from .problem import LinkageProblem

__all__ = ["GROUND", "LINKAGE_EXAMPLES", "Arc", "Circuits", "Construction", "End", "Input", "Joint", "JointLinkage", "Link",
           "LinkageProblem", "LinkCouplerPoint", "Root", "Step", "circuits_of", "linkage_example", "pylinkage_watt_ii"]
