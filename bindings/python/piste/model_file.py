"""A sport's model file: the naming scheme every sport's MJCF follows, and the checker that holds a model to it.

The scheme (the contract) is written once, in docs/sports.md: each player's elements named `left/<part>` /
`right/<part>`, its root body `<prefix>torso` a child of the world, both players the same parts in the same
order with the same numbers, player 1 the mirror of player 0, each player's actuators its action, bounded by
their ctrlrange, and the timestep and integrator set in `<option>` (checked on the file's text: the compiled
model cannot tell a default from a choice). The engine checks the naming part of it too, for `piste rules
check` (sim/src/model_file.rs); this module also compares every number of a part with its counterpart's.

`contract_violations` returns every violation at once, each a sentence naming the element; `load_model_file`
loads a file and raises `ModelError` with all of them. This module is in the package's base layer because it
is a file format, like `actor_file`: the engine's interfaces, the rule checker and the tests all read it, and
it imports nothing of piste but `errors`.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from piste.errors import ModelError, PisteIOError

#: The players' prefixes, player 0 first.
PLAYERS: tuple[str, str] = ("left", "right")
#: The part name of a player's root body.
ROOT = "torso"
#: How far two numbers of a player and its mirror may differ (what the compiler's float rounding leaves).
TOLERANCE = 1e-9

# The kinds of element the contract names, with their MuJoCo object type and their count in a model.
_KINDS: tuple[tuple[str, int, Callable[[mujoco.MjModel], int]], ...] = (
    ("body", mujoco.mjtObj.mjOBJ_BODY, lambda m: m.nbody),
    ("joint", mujoco.mjtObj.mjOBJ_JOINT, lambda m: m.njnt),
    ("geom", mujoco.mjtObj.mjOBJ_GEOM, lambda m: m.ngeom),
    ("site", mujoco.mjtObj.mjOBJ_SITE, lambda m: m.nsite),
    ("actuator", mujoco.mjtObj.mjOBJ_ACTUATOR, lambda m: m.nu),
)

# The numbers a player's element and its mirror must share, per kind (attribute names of MjModel, without
# the kind's prefix). A root body's pos and quat are compared as a mirror instead.
_SAME: dict[str, tuple[str, ...]] = {
    "body": ("pos", "quat", "ipos", "iquat", "mass", "inertia", "dofnum", "gravcomp"),
    "joint": ("type", "pos", "axis", "limited", "range", "stiffness", "margin", "solref", "solimp"),
    "geom": (
        "type",
        "size",
        "pos",
        "quat",
        "contype",
        "conaffinity",
        "condim",
        "priority",
        "friction",
        "solmix",
        "solref",
        "solimp",
        "margin",
        "gap",
    ),
    "site": ("type", "size", "pos", "quat"),
    "actuator": (
        "trntype",
        "dyntype",
        "gaintype",
        "biastype",
        "gear",
        "dynprm",
        "gainprm",
        "biasprm",
        "ctrllimited",
        "ctrlrange",
        "forcelimited",
        "forcerange",
    ),
}
# Per-dof numbers of a joint, compared through its dofs, and the number of dofs of each joint type.
_DOF_SAME = ("armature", "damping", "frictionloss")
_DOFS = {
    int(mujoco.mjtJoint.mjJNT_FREE): 6,
    int(mujoco.mjtJoint.mjJNT_BALL): 3,
    int(mujoco.mjtJoint.mjJNT_SLIDE): 1,
    int(mujoco.mjtJoint.mjJNT_HINGE): 1,
}
# The kind of object an actuator's transmission names.
_TRN_OBJ = {
    int(mujoco.mjtTrn.mjTRN_JOINT): mujoco.mjtObj.mjOBJ_JOINT,
    int(mujoco.mjtTrn.mjTRN_JOINTINPARENT): mujoco.mjtObj.mjOBJ_JOINT,
    int(mujoco.mjtTrn.mjTRN_SITE): mujoco.mjtObj.mjOBJ_SITE,
    int(mujoco.mjtTrn.mjTRN_BODY): mujoco.mjtObj.mjOBJ_BODY,
    int(mujoco.mjtTrn.mjTRN_TENDON): mujoco.mjtObj.mjOBJ_TENDON,
}


@dataclass(frozen=True)
class Player:
    """One player's elements in a model, by kind, in model order (ids into the compiled model)."""

    name: str
    root: int
    bodies: tuple[int, ...]
    joints: tuple[int, ...]
    geoms: tuple[int, ...]
    sites: tuple[int, ...]
    actuators: tuple[int, ...]


def _names(model: mujoco.MjModel, obj: int, count: int) -> list[str]:
    return [mujoco.mj_id2name(model, obj, i) or "" for i in range(count)]


def _prefix(name: str) -> str | None:
    head, sep, _ = name.partition("/")
    return head if sep and head in PLAYERS else None


class _Owners:
    """Which player each element of a model belongs to, from the body tree (None: the arena)."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        bodies = _names(model, mujoco.mjtObj.mjOBJ_BODY, model.nbody)
        roots = {bodies.index(f"{p}/{ROOT}"): p for p in PLAYERS if f"{p}/{ROOT}" in bodies}
        self.roots = {p: i for i, p in roots.items() if model.body_parentid[i] == 0}
        by_root = {i: p for p, i in self.roots.items()}
        self.body = [by_root.get(int(model.body_rootid[i])) if i > 0 else None for i in range(model.nbody)]

    def of(self, kind: str, i: int) -> str | None:
        m = self.model
        if kind == "body":
            return self.body[i]
        if kind == "joint":
            return self.body[m.jnt_bodyid[i]]
        if kind == "geom":
            return self.body[m.geom_bodyid[i]]
        if kind == "site":
            return self.body[m.site_bodyid[i]]
        owners = {self.body[b] for b in self.driven_bodies(i)}
        return owners.pop() if len(owners) == 1 else None

    def driven_bodies(self, actuator: int) -> list[int]:
        """The bodies whose parts actuator `actuator` drives."""
        m = self.model
        target = int(m.actuator_trnid[actuator][0])
        trn = mujoco.mjtTrn(int(m.actuator_trntype[actuator]))
        if trn in (mujoco.mjtTrn.mjTRN_JOINT, mujoco.mjtTrn.mjTRN_JOINTINPARENT):
            return [int(m.jnt_bodyid[target])]
        if trn == mujoco.mjtTrn.mjTRN_SITE:
            return [int(m.site_bodyid[target])]
        if trn == mujoco.mjtTrn.mjTRN_BODY:
            return [target]
        if trn == mujoco.mjtTrn.mjTRN_TENDON:
            out = []
            for w in range(m.tendon_adr[target], m.tendon_adr[target] + m.tendon_num[target]):
                kind, obj = mujoco.mjtWrap(int(m.wrap_type[w])), int(m.wrap_objid[w])
                if kind == mujoco.mjtWrap.mjWRAP_JOINT:
                    out.append(int(m.jnt_bodyid[obj]))
                elif kind == mujoco.mjtWrap.mjWRAP_SITE:
                    out.append(int(m.site_bodyid[obj]))
                elif kind in (mujoco.mjtWrap.mjWRAP_SPHERE, mujoco.mjtWrap.mjWRAP_CYLINDER):
                    out.append(int(m.geom_bodyid[obj]))
            return out
        return []


def players(model: mujoco.MjModel) -> dict[str, Player]:
    """Each player's elements, by the body tree (the model is assumed to follow the contract: check it first)."""
    owners = _Owners(model)
    ids: dict[str, dict[str, list[int]]] = {p: {kind: [] for kind, _, _ in _KINDS} for p in PLAYERS}
    for kind, _, count in _KINDS:
        for i in range(count(model)):
            if (p := owners.of(kind, i)) is not None:
                ids[p][kind].append(i)
    return {
        p: Player(
            name=p,
            root=owners.roots.get(p, -1),
            bodies=tuple(ids[p]["body"]),
            joints=tuple(ids[p]["joint"]),
            geoms=tuple(ids[p]["geom"]),
            sites=tuple(ids[p]["site"]),
            actuators=tuple(ids[p]["actuator"]),
        )
        for p in PLAYERS
    }


def contract_violations(model: mujoco.MjModel) -> list[str]:
    """Every way `model` breaks the model-file contract (the module's docstring), each naming its element;
    empty when it follows the contract. The timestep and integrator are the file's to check
    (`option_violations`)."""
    problems: list[str] = []
    owners = _Owners(model)
    body_names = _names(model, mujoco.mjtObj.mjOBJ_BODY, model.nbody)
    for p in PLAYERS:
        root = f"{p}/{ROOT}"
        if root not in body_names:
            problems.append(f"player {p} has no root body `{root}`")
        elif p not in owners.roots:
            parent = body_names[model.body_parentid[body_names.index(root)]]
            problems.append(f"body `{root}` is inside body `{parent}`: a player's root body is a child of the world")
    parts: dict[str, dict[str, list[tuple[str, int]]]] = {kind: {p: [] for p in PLAYERS} for kind, _, _ in _KINDS}
    for kind, obj, count in _KINDS:
        names = _names(model, obj, count(model))
        for i, name in enumerate(names):
            if kind == "body" and i == 0:
                continue
            owner, prefix = owners.of(kind, i), _prefix(name)
            where = _where(model, kind, i, body_names)
            if not name:
                problems.append(f"{kind} #{i}{where} has no name: every {kind} of a model file is named")
            elif prefix is not None and prefix not in owners.roots:
                # A player without its root body has that one problem reported, not one per element.
                pass
            elif kind == "actuator" and prefix is not None and owner != prefix:
                driven = ", ".join(f"`{body_names[b]}`" for b in owners.driven_bodies(i)) or "nothing"
                problems.append(
                    f"actuator `{name}` drives {driven}, not a part of {prefix}: a player's actuators drive its own parts"
                )
            elif owner is not None and prefix != owner:
                problems.append(f"{kind} `{name}`{where} is part of {owner} but not named `{owner}/...`")
            elif owner is None and prefix is not None:
                problems.append(
                    f"{kind} `{name}`{where} carries the prefix `{prefix}/` but is not inside body `{prefix}/{ROOT}`"
                )
            if owner is not None and prefix == owner:
                parts[kind][owner].append((name.partition("/")[2], i))
    for p in PLAYERS:
        if p in owners.roots and not parts["actuator"][p]:
            problems.append(f"player {p} has no actuator: a player's actuators are its action")
        for part, i in parts["actuator"][p]:
            if not model.actuator_ctrllimited[i]:
                problems.append(
                    f"actuator `{p}/{part}` has no ctrlrange: a player's action is bounded by its actuators' ctrlrange"
                )
    for kind, _, _ in _KINDS:
        problems += _pairing(model, kind, parts[kind])
    if all(p in owners.roots for p in PLAYERS):
        problems += _mirror(model, owners.roots[PLAYERS[0]], owners.roots[PLAYERS[1]])
    return problems


def _where(model: mujoco.MjModel, kind: str, i: int, body_names: list[str]) -> str:
    body = {"joint": model.jnt_bodyid, "geom": model.geom_bodyid, "site": model.site_bodyid}.get(kind)
    if body is None:
        return ""
    name = body_names[body[i]]
    return f" (in body `{name}`)" if name != "world" else " (in the world body)"


def _pairing(model: mujoco.MjModel, kind: str, parts: dict[str, list[tuple[str, int]]]) -> list[str]:
    """The two players' elements of one kind: the same parts in the same order, with the same numbers."""
    (a, left), (b, right) = ((p, parts[p]) for p in PLAYERS)
    problems = []
    left_names, right_names = [n for n, _ in left], [n for n, _ in right]
    for n in left_names:
        if n not in right_names:
            problems.append(f"{kind} `{a}/{n}` has no counterpart `{b}/{n}`")
    for n in right_names:
        if n not in left_names:
            problems.append(f"{kind} `{b}/{n}` has no counterpart `{a}/{n}`")
    common_left = [n for n in left_names if n in right_names]
    common_right = [n for n in right_names if n in left_names]
    if common_left != common_right:
        k = next(k for k, (x, y) in enumerate(zip(common_left, common_right)) if x != y)
        problems.append(
            f"the players' {kind}s are in different orders: `{a}/{common_left[k]}` is matched by "
            f"`{b}/{common_right[k]}` (the parts are paired by their place, so a policy can play either side)"
        )
        return problems
    index = {n: i for n, i in right}
    for n, i in left:
        if n in index:
            problems += _same_numbers(model, kind, f"{a}/{n}", i, f"{b}/{n}", index[n])
    return problems


def _same_numbers(model: mujoco.MjModel, kind: str, left: str, i: int, right: str, j: int) -> list[str]:
    problems = []
    root = kind == "body" and model.body_parentid[i] == 0
    for attr in _SAME[kind]:
        if root and attr in ("pos", "quat"):
            continue
        values = getattr(model, f"jnt_{attr}" if kind == "joint" else f"{kind}_{attr}")
        x, y = np.asarray(values[i], dtype=float), np.asarray(values[j], dtype=float)
        if not np.allclose(x, y, rtol=0, atol=TOLERANCE):
            problems.append(f"{kind} `{right}` differs from `{left}` in {attr}: {_fmt(y)} against {_fmt(x)}")
    if kind == "joint":
        dofs = _DOFS[int(model.jnt_type[i])]
        for attr in _DOF_SAME:
            values = getattr(model, f"dof_{attr}")
            x, y = (values[model.jnt_dofadr[k] : model.jnt_dofadr[k] + dofs] for k in (i, j))
            if not np.allclose(x, y, rtol=0, atol=TOLERANCE):
                problems.append(f"joint `{right}` differs from `{left}` in {attr}: {_fmt(y)} against {_fmt(x)}")
    parent = {
        "body": model.body_parentid,
        "joint": model.jnt_bodyid,
        "geom": model.geom_bodyid,
        "site": model.site_bodyid,
    }.get(kind)
    if parent is not None and not root:
        pa, pb = (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, parent[k]) or "" for k in (i, j))
        if pa.partition("/")[2] != pb.partition("/")[2]:
            problems.append(f"{kind} `{right}` is in body `{pb}`, its counterpart `{left}` in `{pa}`")
    if kind == "actuator" and int(model.actuator_trntype[i]) == int(model.actuator_trntype[j]):
        obj = _TRN_OBJ.get(int(model.actuator_trntype[i]))
        if obj is not None:
            ta, tb = (mujoco.mj_id2name(model, obj, int(model.actuator_trnid[k][0])) or "" for k in (i, j))
            if ta.partition("/")[2] != tb.partition("/")[2]:
                problems.append(f"actuator `{right}` drives `{tb}`, its counterpart `{left}` drives `{ta}`")
    return problems


def _mirror(model: mujoco.MjModel, left: int, right: int) -> list[str]:
    """The right root body is the left one turned 180 degrees about the vertical axis through the centre."""
    pos = model.body_pos[left] * np.array([-1.0, -1.0, 1.0]) + 0.0  # (+ 0.0: no -0 in a message)
    quat = np.zeros(4)
    mujoco.mju_mulQuat(quat, np.array([0.0, 0.0, 0.0, 1.0]), model.body_quat[left])
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, right)
    problems = []
    if not np.allclose(model.body_pos[right], pos, rtol=0, atol=TOLERANCE):
        problems.append(
            f"body `{name}` is at {_fmt(model.body_pos[right])}: the mirror of player 0's root is at {_fmt(pos)}"
        )
    q = model.body_quat[right]
    if not (np.allclose(q, quat, rtol=0, atol=TOLERANCE) or np.allclose(q, -quat, rtol=0, atol=TOLERANCE)):
        problems.append(
            f"body `{name}` has quat {_fmt(q)}: the mirror of player 0's root (turned 180 degrees about the "
            f"vertical) has quat {_fmt(quat)}"
        )
    return problems


def _fmt(x: np.ndarray | float) -> str:
    a = np.atleast_1d(np.asarray(x, dtype=float))
    return " ".join(f"{v:.6g}" for v in a) if a.size > 1 else f"{a[0]:.6g}"


def option_violations(path: Path) -> list[str]:
    """The file's `<option>` must set `timestep` and `integrator` (in the file or a file it includes)."""
    missing = {"timestep", "integrator"}
    seen: set[Path] = set()
    todo = [path]
    while todo and missing:
        f = todo.pop()
        if f in seen or not f.is_file():
            continue
        seen.add(f)
        try:
            root = ET.parse(f).getroot()
        except ET.ParseError:
            continue  # MuJoCo's own loader reports a file that is not XML.
        for option in root.iter("option"):
            missing -= set(option.attrib)
        todo += [f.parent / inc.attrib["file"] for inc in root.iter("include") if "file" in inc.attrib]
    return [f"<option> does not set `{a}`: a model file sets its timestep and integrator" for a in sorted(missing)]


def load_model_file(path: str | Path) -> mujoco.MjModel:
    """Loads the model file at `path` and checks it against the contract.

    Raises:
        PisteIOError: the file cannot be read.
        ModelError: MuJoCo cannot load it, or it breaks the contract (the message lists every violation).
    """
    path = Path(path)
    if not path.is_file():
        raise PisteIOError(f"{path}: no such model file")
    try:
        model = mujoco.MjModel.from_xml_path(str(path))
    except ValueError as e:
        raise ModelError(f"{path}: MuJoCo cannot load the model: {e}") from None
    problems = option_violations(path) + contract_violations(model)
    if problems:
        lines = "\n".join(f"  - {p}" for p in problems)
        raise ModelError(f"{path} breaks the model-file contract ({len(problems)} problems):\n{lines}")
    return model
