"""Named, dimensioned linkages (api.md, "Linkages": `GET /v1/mechanisms/examples`): slider-crank,
inverted slider-crank, four-bar, Watt I and II, Stephenson III, Jansen's and Klann's linkages, a
Scotch yoke, a crank shaper and arms driven by cylinders, as plain descriptions (joints with drawn
positions, links, inputs). The drawn positions are built here from the dimensions, one dyad at a
time, in the assembly each is usually drawn in.
"""

from __future__ import annotations

import numpy as np

__all__ = ["LINKAGE_EXAMPLES", "linkage_example", "pylinkage_watt_ii"]


def _dyad(a, b, la: float, lb: float, sign: float) -> list[float]:
    """The point at `la` from `a` and `lb` from `b`, left of a -> b for sign +1."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    v = b - a
    d2 = float(v @ v)
    k = la * la - lb * lb + d2
    h = np.sqrt(max(4 * la * la * d2 - k * k, 0.0))
    return (a + (k * v + sign * h * np.array([-v[1], v[0]])) / (2 * d2)).tolist()


def _polar(o, r: float, deg: float) -> list[float]:
    t = np.radians(deg)
    return [float(o[0] + r * np.cos(t)), float(o[1] + r * np.sin(t))]


def _pin(name: str, at, ground: bool = False) -> dict:
    return {"name": name, "at": [float(at[0]), float(at[1])], **({"ground": True} if ground else {})}


def slider_crank() -> dict:
    pivot, A = [0.0, 0.0], _polar([0, 0], 1.0, 50)
    offset = 0.25
    x = A[0] + np.sqrt(3.0 ** 2 - (offset - A[1]) ** 2)
    return {"joints": [_pin("O", pivot, True), _pin("A", A),
                       {"name": "B", "at": [float(x), offset], "slider": {"guide": "ground", "axis": [1.0, 0.0]}}],
            "links": [{"name": "crank", "joints": ["O", "A"]}, {"name": "rod", "joints": ["A", "B"]}],
            "inputs": [{"name": "crank", "crank": "crank", "at": "O"}]}


def inverted_slider_crank() -> dict:
    pivot, P, A = [0.0, 0.0], [2.0, 0.0], _polar([0, 0], 1.0, 60)
    axis = (np.array(A) - np.array(P)) / np.hypot(*(np.array(A) - np.array(P)))
    tip = (np.array(P) + 3.0 * axis).tolist()
    return {"joints": [_pin("O", pivot, True), _pin("P", P, True),
                       {"name": "A", "at": A, "slider": {"guide": "slot", "axis": axis.tolist()}}, _pin("T", tip)],
            "links": [{"name": "crank", "joints": ["O", "A"]}, {"name": "slot", "joints": ["P", "T", "A"]}],
            "inputs": [{"name": "crank", "crank": "crank", "at": "O"}]}


def four_bar() -> dict:
    O2, O4 = [0.0, 0.0], [4.0, 0.0]
    A = _polar(O2, 1.5, 60)
    B = _dyad(A, O4, 4.5, 3.0, -1)
    return {"joints": [_pin("O2", O2, True), _pin("O4", O4, True), _pin("A", A), _pin("B", B)],
            "links": [{"name": "crank", "joints": ["O2", "A"]}, {"name": "coupler", "joints": ["A", "B"]},
                      {"name": "rocker", "joints": ["O4", "B"]}],
            "inputs": [{"name": "crank", "crank": "crank", "at": "O2"}]}


def watt_i() -> dict:
    """Watt I: the two ternary links (the coupler and the rocker) joined at B, the ground binary."""
    O2, O4 = [0.0, 0.0], [4.0, 0.0]
    A = _polar(O2, 1.2, 70)
    B = _dyad(A, O4, 4.0, 3.2, -1)
    E = _dyad(A, B, 2.0, 2.6, -1)
    F = _dyad(O4, B, 2.0, 1.7, -1)
    G = _dyad(E, F, 2.4, 2.2, -1)
    return {"joints": [_pin("O2", O2, True), _pin("O4", O4, True), _pin("A", A), _pin("B", B), _pin("E", E),
                       _pin("F", F), _pin("G", G)],
            "links": [{"name": "crank", "joints": ["O2", "A"]}, {"name": "coupler", "joints": ["A", "B", "E"]},
                      {"name": "rocker", "joints": ["O4", "B", "F"]}, {"name": "link5", "joints": ["E", "G"]},
                      {"name": "link6", "joints": ["F", "G"]}],
            "inputs": [{"name": "crank", "crank": "crank", "at": "O2"}]}


def watt_ii() -> dict:
    """Watt II: two four-bars in series, the ternary ground and the ternary rocker joined at O4."""
    O2, O4, O6 = [0.0, 0.0], [3.0, 0.0], [6.5, 0.5]
    A = _polar(O2, 1.0, 45)
    B = _dyad(A, O4, 3.2, 2.2, 1)
    C = _dyad(O4, B, 2.0, 1.8, 1)
    D = _dyad(C, O6, 3.6, 2.4, 1)
    return {"joints": [_pin("O2", O2, True), _pin("O4", O4, True), _pin("O6", O6, True), _pin("A", A), _pin("B", B),
                       _pin("C", C), _pin("D", D)],
            "links": [{"name": "crank", "joints": ["O2", "A"]}, {"name": "coupler", "joints": ["A", "B"]},
                      {"name": "rocker", "joints": ["O4", "B", "C"]}, {"name": "coupler2", "joints": ["C", "D"]},
                      {"name": "output", "joints": ["O6", "D"]}],
            "inputs": [{"name": "crank", "crank": "crank", "at": "O2"}]}


def stephenson_iii() -> dict:
    """Stephenson III: a four-bar whose ternary coupler drives a dyad to a third ground pin."""
    O2, O4, O6 = [0.0, 0.0], [3.5, 0.0], [1.5, -3.0]
    A = _polar(O2, 1.0, 80)
    B = _dyad(A, O4, 3.4, 2.6, -1)
    C = _dyad(A, B, 2.2, 2.0, -1)
    D = _dyad(C, O6, 2.8, 2.0, -1)
    return {"joints": [_pin("O2", O2, True), _pin("O4", O4, True), _pin("O6", O6, True), _pin("A", A), _pin("B", B),
                       _pin("C", C), _pin("D", D)],
            "links": [{"name": "crank", "joints": ["O2", "A"]}, {"name": "coupler", "joints": ["A", "B", "C"]},
                      {"name": "rocker", "joints": ["O4", "B"]}, {"name": "link5", "joints": ["C", "D"]},
                      {"name": "output", "joints": ["O6", "D"]}],
            "inputs": [{"name": "crank", "crank": "crank", "at": "O2"}]}


def jansen() -> dict:
    """Jansen's leg with his published dimensions (a = 38, l = 7.8 to the fixed pivot, m = 15 the crank)."""
    a, b, c, d, e, f, g, h, i, j, k, el, m = 38.0, 41.5, 39.3, 40.1, 55.8, 39.4, 36.7, 65.7, 49.0, 50.0, 61.9, 7.8, 15.0
    pivot, B = [0.0, 0.0], [-a, -el]
    A = _polar(pivot, m, 30)
    C = _dyad(A, B, j, b, -1)  # above the line of the crank and the fixed pivot
    D = _dyad(A, B, k, c, 1)  # below it
    E = _dyad(B, C, d, e, 1)
    F = _dyad(E, D, f, g, -1)  # the knee
    G = _dyad(F, D, h, i, -1)  # the foot, lowest
    return {"joints": [_pin("O", pivot, True), _pin("B", B, True), _pin("A", A), _pin("C", C), _pin("D", D), _pin("E", E),
                       _pin("F", F), _pin("foot", G)],
            "links": [{"name": "crank", "joints": ["O", "A"]}, {"name": "j", "joints": ["A", "C"]},
                      {"name": "k", "joints": ["A", "D"]}, {"name": "bde", "joints": ["B", "C", "E"]},
                      {"name": "c", "joints": ["B", "D"]}, {"name": "f", "joints": ["E", "F"]},
                      {"name": "leg", "joints": ["D", "F", "foot"]}],
            "inputs": [{"name": "crank", "crank": "crank", "at": "O"}]}


def klann() -> dict:
    """Klann's leg: a crank, a ternary coupler on a grounded rocker, and the leg (ternary) held by a
    second grounded rocker."""
    pivot, P1, P2 = [0.0, 0.0], [-1.5, 0.8], [-1.9, 2.2]
    A = _polar(pivot, 0.6, 20)
    B = _dyad(A, P1, 1.9, 1.0, 1)
    C = _dyad(A, B, 2.6, 1.3, -1)
    D = _dyad(C, P2, 1.6, 1.1, 1)
    foot = _dyad(C, D, 3.4, 4.2, -1)
    return {"joints": [_pin("O", pivot, True), _pin("P1", P1, True), _pin("P2", P2, True), _pin("A", A), _pin("B", B),
                       _pin("C", C), _pin("D", D), _pin("foot", foot)],
            "links": [{"name": "crank", "joints": ["O", "A"]}, {"name": "coupler", "joints": ["A", "B", "C"]},
                      {"name": "rocker1", "joints": ["P1", "B"]}, {"name": "leg", "joints": ["C", "D", "foot"]},
                      {"name": "rocker2", "joints": ["P2", "D"]}],
            "inputs": [{"name": "crank", "crank": "crank", "at": "O"}]}


def two_cylinder_arm() -> dict:
    """An arm on a ground pivot O: the boom raised by a cylinder from the ground pin P, the stick
    pinned to the boom's end K and swung by a cylinder from the boom's point R; two inputs."""
    pivot, P = [0.0, 0.0], [0.8, -0.6]
    Q = [1.2, 0.5]     # the boom cylinder's eye on the boom
    K = [3.0, 1.4]     # the boom's end: the stick's pin
    R = [2.0, 1.3]     # the stick cylinder's base on the boom
    T = [3.3, 1.9]     # the stick cylinder's eye on the stick
    tip = [4.2, 0.2]   # the stick's tip
    d = lambda a, b: float(np.hypot(a[0] - b[0], a[1] - b[1]))  # noqa: E731
    return {"joints": [_pin("O", pivot, True), _pin("P", P, True), _pin("Q", Q), _pin("K", K), _pin("R", R), _pin("T", T),
                       _pin("tip", tip)],
            "links": [{"name": "boom", "joints": ["O", "Q", "R", "K"]}, {"name": "stick", "joints": ["K", "T", "tip"]}],
            "inputs": [{"name": "boom_cylinder", "actuator": ["P", "Q"], "stroke": [0.6 * d(P, Q), 1.5 * d(P, Q)]},
                       {"name": "stick_cylinder", "actuator": ["R", "T"], "stroke": [0.6 * d(R, T), 1.6 * d(R, T)]}]}


def excavator_arm() -> dict:
    """An excavator's arm: the boom on the ground pivot O raised by a cylinder from the ground pin
    P, the stick on the boom's end K swung by a cylinder from the boom's point R, and the bucket
    on the stick's end L turned by a third cylinder from the stick's point U through a four-bar
    (the side link from the stick's point M to the cylinder's eye E, the dogbone from E to the
    bucket's pin N); three inputs."""
    pivot, P = [0.0, 0.0], [0.8, -0.6]
    Q = [1.2, 0.5]     # the boom cylinder's eye on the boom
    K = [3.0, 1.4]     # the boom's end: the stick's pin
    R = [2.0, 1.3]     # the stick cylinder's base on the boom
    T = [3.3, 1.9]     # the stick cylinder's eye on the stick
    U = [3.5, 1.3]     # the bucket cylinder's base on the stick
    M = [3.95, 0.62]   # the side link's pin on the stick
    L = [4.2, 0.2]     # the stick's end: the bucket's pin
    E = [4.25, 0.75]   # the bucket cylinder's eye: side link and dogbone
    N = [4.45, 0.35]   # the dogbone's pin on the bucket
    tooth = [4.7, -0.4]
    d = lambda a, b: float(np.hypot(a[0] - b[0], a[1] - b[1]))  # noqa: E731
    return {"joints": [_pin("O", pivot, True), _pin("P", P, True), _pin("Q", Q), _pin("K", K), _pin("R", R), _pin("T", T),
                       _pin("U", U), _pin("M", M), _pin("L", L), _pin("E", E), _pin("N", N), _pin("tooth", tooth)],
            "links": [{"name": "boom", "joints": ["O", "Q", "R", "K"]}, {"name": "stick", "joints": ["K", "T", "U", "M", "L"]},
                      {"name": "side_link", "joints": ["M", "E"]}, {"name": "dogbone", "joints": ["E", "N"]},
                      {"name": "bucket", "joints": ["L", "N", "tooth"]}],
            "inputs": [{"name": "boom_cylinder", "actuator": ["P", "Q"], "stroke": [0.6 * d(P, Q), 1.5 * d(P, Q)]},
                       {"name": "stick_cylinder", "actuator": ["R", "T"], "stroke": [0.6 * d(R, T), 1.6 * d(R, T)]},
                       {"name": "bucket_cylinder", "actuator": ["U", "E"], "stroke": [0.7 * d(U, E), 1.3 * d(U, E)]}],
            "coupler_points": [{"name": "tooth_tip", "link": "bucket", "along": 0.0, "normal": 0.0}]}


def _slider(name: str, at, guide: str, axis) -> dict:
    return {"name": name, "at": [float(at[0]), float(at[1])], "slider": {"guide": guide, "axis": [float(axis[0]), float(axis[1])]}}


def scotch_yoke() -> dict:
    """A Scotch yoke: the crank's pin C runs in the yoke's upright slot, the yoke slides on the
    ground along x on two shoes (an RPP dyad): the yoke's stroke is the crank's cosine."""
    C = _polar([0.0, 0.0], 1.0, 40)
    D1, D2 = [C[0] + 1.5, 0.0], [C[0] + 3.0, 0.0]
    return {"joints": [_pin("O", [0.0, 0.0], True), _slider("C", C, "yoke", [0.0, 1.0]),
                       _slider("D1", D1, "ground", [1.0, 0.0]), _slider("D2", D2, "ground", [1.0, 0.0])],
            "links": [{"name": "crank", "joints": ["O", "C"]}, {"name": "yoke", "joints": ["D1", "D2", "C"]}],
            "inputs": [{"name": "crank", "crank": "crank", "at": "O"}]}


def crank_shaper() -> dict:
    """Whitworth's quick return (a crank shaper): the crank's pin C runs in the slotted rocker,
    whose slot drives the ram's pin F; the ram slides on the ground along x on two shoes (a PRP
    dyad: the ram's track and the rocker's slot, which swings at most 30 degrees off upright)."""
    O2, O1 = np.array([0.0, 0.0]), np.array([0.0, 1.0])
    C = np.array(_polar(O1, 0.5, 30))
    axis = C / np.hypot(*C)
    T = 2.2 * axis
    F = axis * (2.0 / axis[1])
    return {"joints": [_pin("O1", O1, True), _pin("O2", O2, True), _slider("C", C, "rocker", axis), _pin("T", T),
                       _slider("F", F, "rocker", axis), _slider("E1", [F[0] - 0.6, 2.0], "ground", [1.0, 0.0]),
                       _slider("E2", [F[0] + 0.6, 2.0], "ground", [1.0, 0.0])],
            "links": [{"name": "crank", "joints": ["O1", "C"]}, {"name": "rocker", "joints": ["O2", "T", "C", "F"]},
                      {"name": "ram", "joints": ["E1", "E2", "F"]}],
            "inputs": [{"name": "crank", "crank": "crank", "at": "O1"}]}


#: name -> (what it is, its description's builder)
LINKAGE_EXAMPLES = {
    "slider-crank": ("a crank driving a slider through a rod, the slot offset 0.25 from the crank's pivot", slider_crank),
    "inverted-slider-crank": ("a crank whose end slides in a slotted link pinned to the ground", inverted_slider_crank),
    "four-bar": ("a crank-rocker four-bar given as joints and links", four_bar),
    "watt-i": ("Watt I six-bar: the ternary coupler and rocker joined, a dyad between them", watt_i),
    "watt-ii": ("Watt II six-bar: two four-bars in series", watt_ii),
    "stephenson-iii": ("Stephenson III six-bar: a four-bar's ternary coupler drives a dyad to the ground", stephenson_iii),
    "jansen": ("Jansen's Strandbeest leg, his published dimensions", jansen),
    "klann": ("Klann's walking leg", klann),
    "two-cylinder-arm": ("a boom and a stick, each swung by a hydraulic cylinder: two inputs", two_cylinder_arm),
    "scotch-yoke": ("a crank whose pin runs in the slot of a yoke sliding on the ground (an RPP dyad)", scotch_yoke),
    "crank-shaper": ("Whitworth's quick return: a slotted rocker drives a ram sliding on the ground (a PRP dyad)",
                     crank_shaper),
    "excavator-arm": ("an excavator's boom and stick, each swung by a cylinder, and its bucket turned by a third "
                      "through a four-bar: three inputs", excavator_arm),
}


def linkage_example(name: str) -> dict:
    """The description of example `name` (KeyError for an unknown one)."""
    return LINKAGE_EXAMPLES[name][1]()


def pylinkage_watt_ii(omega: float = 0.05) -> dict:
    """A Watt II six-bar in pylinkage's mechanism JSON, as `mechanism_to_dict` writes it for one
    built by pylinkage's `MechanismBuilder` (crank 1 at `O2`, turning `omega` radians per step from
    0.7; coupler 3.2; a ternary rocker at `O4`; coupler 3.6; output 2.4 at `O6`): what
    `{"mechanism": {"pylinkage": ...}}` takes."""
    joints = [("coupler.0_crank.tip", "revolute", [0.7648421872844885, 0.644217687237691]),
              ("coupler.1_rocker.q", "revolute", [2.3884568967170763, -2.113294828656686]),
              ("ground.O6_output.1", "ground", [6.5, 0.5]),
              ("coupler2.1_output.0", "revolute", [7.511533695998855, -1.6764189812301524]),
              ("coupler2.0_rocker.r", "revolute", [3.915196160597356, -1.5140726493890109]),
              ("crank.motor_ground.O2", "ground", [0.0, 0.0]), ("ground.O4_rocker.p", "ground", [3.0, 0.0])]
    links = [("ground", "ground", ["crank.motor_ground.O2", "ground.O4_rocker.p", "ground.O6_output.1"]),
             ("crank", "driver", ["crank.motor_ground.O2", "coupler.0_crank.tip"]),
             ("coupler", "link", ["coupler.0_crank.tip", "coupler.1_rocker.q"]),
             ("rocker", "link", ["ground.O4_rocker.p", "coupler.1_rocker.q", "coupler2.0_rocker.r"]),
             ("coupler2", "link", ["coupler2.0_rocker.r", "coupler2.1_output.0"]),
             ("output", "link", ["coupler2.1_output.0", "ground.O6_output.1"])]
    driver = {"angular_velocity": omega, "initial_angle": 0.7, "motor_joint": "crank.motor_ground.O2"}
    return {"name": "watt2", "joints": [{"id": i, "type": t, "position": p} for i, t, p in joints],
            "links": [{"id": i, "type": t, "joints": j, **(driver if t == "driver" else {})} for i, t, j in links],
            "ground": "ground"}
