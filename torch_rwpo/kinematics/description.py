"""URDF descriptions: the schema of the kinematic and physical elements, parsing, graph checks.

The file is parsed once with lxml (entity resolution and network access off), checked
element by element (every number of ``<link>``, ``<joint>`` and ``<material>`` elements,
every element they require), then as a graph (references, one parent per link, no
cycles, one root) and for its mimic joints (which joint each one follows, no cycles).
Everything else a URDF may carry - ``<transmission>``, ``<gazebo>``, ``<ros2_control>``
and any other extension - is ignored, as are mesh files (``package://`` or relative
paths are not resolved: kinematics needs none).

pytorch-kinematics (pk) builds the chain from a *kinematic document* made of the checked
tree: the links (names and origins) and joints (type, origin, axis, parent, child,
limits) and nothing else, so pk's parser never meets an element it cannot read, and
normalised to the URDF specification where pk departs from it. Every problem becomes a
one-line ValueError that names the file and, where there is one, the line.
"""

from __future__ import annotations

import copy
import math
import re
from collections.abc import Sequence
from typing import NamedTuple

from lxml import etree

from torch_rwpo._checks import one_line

__all__ = ["Mimic", "Urdf", "Problems", "parse_urdf", "check_chain_ends", "child_elements",
           "format_names"]

_SUPPORTED_JOINTS = ("revolute", "continuous", "prismatic", "fixed")

#: Joint types of the URDF specification; Kinematics supports ``_SUPPORTED_JOINTS``.
_URDF_JOINTS = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
_MOVABLE_JOINTS = ("revolute", "continuous", "prismatic")
_MAX_PROBLEMS = 6  # problems listed in one message
_MAX_NAMES = 12  # names listed in one problem
_LINE_SUFFIX = re.compile(r",? line \d+, column \d+\s*$")


class _Attr(NamedTuple):
    """An attribute rule: ``count`` numbers, or a non-empty string if ``count == 0``."""

    count: int
    required: bool = False
    sign: str = ""  # "", "nonneg" or "positive"


class _Elem(NamedTuple):
    """An element rule: its attributes and child elements (tag -> rule, required, repeated).

    ``one_of``: the element holds exactly one child element, one of ``children``
    (``<geometry>``).
    """

    attrs: dict[str, _Attr]
    children: dict[str, tuple[_Elem, bool, bool]]
    one_of: bool = False


def _geometry(sign: str) -> _Elem:
    shapes = {
        "box": _Elem({"size": _Attr(3, True, sign)}, {}),
        "cylinder": _Elem({"radius": _Attr(1, True, sign), "length": _Attr(1, True, sign)}, {}),
        "capsule": _Elem({"radius": _Attr(1, True, sign), "length": _Attr(1, True, sign)}, {}),
        "sphere": _Elem({"radius": _Attr(1, True, sign)}, {}),
        "mesh": _Elem({"filename": _Attr(0, True), "scale": _Attr(3)}, {}),
    }
    return _Elem({}, {tag: (rule, False, False) for tag, rule in shapes.items()}, one_of=True)


_ORIGIN = _Elem({"xyz": _Attr(3), "rpy": _Attr(3)}, {})
_MATERIAL = _Elem({"name": _Attr(0, True)}, {
    "color": (_Elem({"rgba": _Attr(4, True)}, {}), False, False),
    "texture": (_Elem({"filename": _Attr(0, True)}, {}), False, False),
})
_INERTIA = _Elem({key: _Attr(1, True) for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}, {})
_LINK = _Elem({}, {
    "origin": (_ORIGIN, False, False),  # not in the URDF specification, but pk applies it
    "inertial": (_Elem({}, {
        "origin": (_ORIGIN, False, False),
        "mass": (_Elem({"value": _Attr(1, True, "nonneg")}, {}), True, False),
        "inertia": (_INERTIA, False, False),
    }), False, False),
    "visual": (_Elem({}, {
        "origin": (_ORIGIN, False, False),
        "geometry": (_geometry("nonneg"), True, False),
        "material": (_MATERIAL, False, False),
    }), False, True),
    "collision": (_Elem({}, {
        "origin": (_ORIGIN, False, False),
        "geometry": (_geometry("positive"), True, False),
    }), False, True),
})
_LINK_REF = _Elem({"link": _Attr(0, True)}, {})
_JOINT = _Elem({}, {
    "origin": (_ORIGIN, False, False),
    "axis": (_Elem({"xyz": _Attr(3, True)}, {}), False, False),
    "parent": (_LINK_REF, True, False),
    "child": (_LINK_REF, True, False),
    "limit": (_Elem({"lower": _Attr(1), "upper": _Attr(1), "effort": _Attr(1, True, "nonneg"),
                     "velocity": _Attr(1, True, "nonneg")}, {}), False, False),
    "dynamics": (_Elem({"damping": _Attr(1), "friction": _Attr(1)}, {}), False, False),
    "safety_controller": (_Elem({"k_velocity": _Attr(1, True), "k_position": _Attr(1),
                                 "soft_lower_limit": _Attr(1), "soft_upper_limit": _Attr(1)},
                                {}), False, False),
    "calibration": (_Elem({"rising": _Attr(1), "falling": _Attr(1)}, {}), False, False),
    "mimic": (_Elem({"joint": _Attr(0, True), "multiplier": _Attr(1), "offset": _Attr(1)}, {}),
              False, False),
})


class Problems:
    """Problems found in one robot description (URDF, or MJCF in
    :mod:`~torch_rwpo.kinematics.mjcf`), each with the line it refers to; raised together,
    in one line naming the file."""

    def __init__(self):
        self.items: list[str] = []

    def add(self, elem, text: str) -> None:
        line = getattr(elem, "sourceline", None)
        self.items.append(f"line {line}: {text}" if line else text)

    def raise_if_any(self, name: str) -> None:
        if not self.items:
            return
        shown = self.items[:_MAX_PROBLEMS]
        more = len(self.items) - len(shown)
        raise ValueError(f"{name}: " + "; ".join(shown)
                         + (f"; and {more} more problem{'s' * (more > 1)}" if more else ""))


def _short(text: str, limit: int = 40) -> str:
    """``repr`` of ``text``, shortened to about ``limit`` characters."""
    return repr(text if len(text) <= limit else text[:limit] + "...")


def format_names(names: Sequence[str]) -> str:
    """The first few of ``names``, comma-separated, and how many there are in all."""
    shown = ", ".join(names[:_MAX_NAMES])
    return shown + (f", ... ({len(names)} in all)" if len(names) > _MAX_NAMES else "")


def child_elements(elem, tag: str | None = None) -> list:
    """Child elements of ``elem`` (no comments or processing instructions), by ``tag``."""
    return [c for c in elem if isinstance(c.tag, str) and (tag is None or c.tag == tag)]


def _floats(raw: str | None, count: int) -> list[float] | None:
    """``count`` finite numbers from ``raw``, or None."""
    if raw is None:
        return None
    try:
        values = [float(t) for t in raw.split()]
    except ValueError:
        return None
    return values if len(values) == count and all(map(math.isfinite, values)) else None


def _check_attr(elem, attr: str, rule: _Attr, where: str, problems: Problems) -> None:
    raw = elem.get(attr)
    if raw is None:
        if rule.required:
            problems.add(elem, f"{where} has no {attr!r} attribute")
        return
    if rule.count == 0:
        if not raw.strip():
            problems.add(elem, f"{where} has an empty {attr!r} attribute")
        return
    tokens = raw.split()
    if len(tokens) != rule.count:
        need = "1 number" if rule.count == 1 else f"{rule.count} numbers"
        problems.add(elem, f"{where} {attr}={_short(raw)} needs {need}, got {len(tokens)}")
        return
    for token in tokens:
        try:
            value = float(token)
        except ValueError:
            problems.add(elem, f"{where} {attr}={_short(raw)}: {_short(token)} is not a number")
            return
        if not math.isfinite(value):
            problems.add(elem, f"{where} {attr}={_short(raw)} is not finite")
            return
        if (rule.sign == "positive" and value <= 0) or (rule.sign == "nonneg" and value < 0):
            problems.add(elem, f"{where} {attr}={_short(raw)} must be "
                               f"{'positive' if rule.sign == 'positive' else 'non-negative'}")
            return


def _check_element(elem, rule: _Elem, where: str, problems: Problems) -> None:
    """Check ``elem`` and its children recursively against ``rule``."""
    for attr, attr_rule in rule.attrs.items():
        _check_attr(elem, attr, attr_rule, where, problems)
    children = child_elements(elem)
    if rule.one_of:
        tags = [c.tag for c in children]
        if len(tags) != 1 or tags[0] not in rule.children:
            found = ", ".join(f"<{t}>" for t in tags) or "nothing"
            problems.add(elem, f"{where} must hold exactly one of "
                               f"{', '.join(f'<{t}>' for t in rule.children)}, found {found}")
    for tag, (sub, required, repeated) in rule.children.items():
        found = [c for c in children if c.tag == tag]
        if required and not found:
            problems.add(elem, f"{where} has no <{tag}> element")
        elif len(found) > 1 and not repeated:
            problems.add(found[1], f"{where} has {len(found)} <{tag}> elements, at most one "
                                   f"is allowed")
        sep = "/" if where.endswith(">") or where.endswith("]") else " "
        for i, child in enumerate(found[:None if repeated else 1]):
            index = f"[{i + 1}]" if repeated and len(found) > 1 else ""
            _check_element(child, sub, f"{where}{sep}<{tag}>{index}", problems)


def _named(elems: Sequence, kind: str, problems: Problems) -> dict[str, object]:
    """``{name: element}`` of the named ``elems``; missing, empty and duplicate names."""
    named: dict[str, object] = {}
    duplicates: dict[str, list[int]] = {}
    for i, elem in enumerate(elems):
        name = elem.get("name")
        if name is None or not name.strip():
            problems.add(elem, f"<{kind}> number {i + 1} has "
                               f"{'no name attribute' if name is None else 'an empty name'}")
        elif name in named:
            duplicates.setdefault(name, [named[name].sourceline]).append(elem.sourceline)
        else:
            named[name] = elem
    if duplicates:
        lines = "; ".join(f"{n!r} at lines {', '.join(map(str, ls))}"
                          for n, ls in list(duplicates.items())[:_MAX_NAMES])
        problems.add(None, f"duplicate {kind} names {sorted(duplicates)[:_MAX_NAMES]} ({lines})")
    return named


class Mimic(NamedTuple):
    """A mimic joint's rule: ``q = multiplier * q[joint] + offset``, ``joint`` not a mimic."""

    joint: str
    multiplier: float
    offset: float


class Urdf(NamedTuple):
    """A validated URDF: its tree as far as a chain needs it, and the document pk builds."""

    links: list[str]  # in document order
    parent: dict[str, tuple[str, str]]  # child link -> (joint, parent link)
    joint_type: dict[str, str]  # joint -> type
    root: str
    document: bytes  # the kinematic document (links and joints only), normalised for pk
    mimic: dict[str, Mimic]  # mimic joint -> its rule, resolved to a joint that is no mimic
    joint_line: dict[str, int]  # joint -> line of its element
    tree: object  # the whole validated document (lxml element), as the file has it


def parse_urdf(data: bytes, name: str) -> Urdf:
    """Parse and validate URDF ``data``; ValueError naming ``name`` on any problem."""
    parser = etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=False)
    try:
        root = etree.fromstring(data, parser)
    except etree.XMLSyntaxError as err:
        line, column = err.position if err.position else (err.lineno, 0)
        msg = _LINE_SUFFIX.sub("", " ".join((err.msg or str(err)).split()))
        hint = " (truncated file?)" if line >= data.count(b"\n") + 1 and data.strip() else ""
        raise ValueError(f"{name}: not a well-formed URDF (XML) file: error at line {line}, "
                         f"column {column}: {msg}{hint}") from err
    except (etree.LxmlError, ValueError) as err:
        raise ValueError(f"{name}: not a well-formed URDF (XML) file: {one_line(err)}") from err
    if root.tag != "robot":
        raise ValueError(f"{name}: not a URDF file: its root element is <{root.tag}>, "
                         f"expected <robot>")
    problems = Problems()
    dtd = root.getroottree().docinfo.internalDTD
    if dtd is not None and list(dtd.iterentities()):
        problems.add(root, "the document declares XML entities, which are not supported")
    links = _named(child_elements(root, "link"), "link", problems)
    joints = _named(child_elements(root, "joint"), "joint", problems)
    for link_name, elem in links.items():
        _check_element(elem, _LINK, f"link {link_name!r}", problems)
    for elem in child_elements(root, "material"):
        _check_element(elem, _MATERIAL, "<material>", problems)
    if not links:
        problems.add(root, "the URDF has no <link> elements")
    elif not joints and not problems.items:
        problems.add(root, "the URDF has no <joint> elements")

    joint_type: dict[str, str] = {}
    mimics: dict[str, tuple[str, float, float]] = {}  # joint -> (joint, multiplier, offset)
    edges = []  # (joint, parent link, child link, element) with both links defined
    for joint_name, elem in joints.items():
        where = f"joint {joint_name!r}"
        _check_element(elem, _JOINT, where, problems)
        kind = elem.get("type")
        joint_type[joint_name] = kind
        supported = ", ".join(_SUPPORTED_JOINTS)
        if kind is None:
            problems.add(elem, f"{where} has no 'type' attribute (expected {supported})")
        elif kind not in _URDF_JOINTS:
            problems.add(elem, f"{where} has unknown type {_short(kind)} (expected {supported})")
        elif kind not in _SUPPORTED_JOINTS:
            problems.add(elem, f"{where} has type {kind!r}, which Kinematics does not support "
                               f"(supported types: {supported})")
        for mimic in child_elements(elem, "mimic")[:1]:
            leader = mimic.get("joint")
            factors = [_floats(mimic.get(a, default), 1) for a, default in
                       (("multiplier", "1"), ("offset", "0"))]
            if leader is None or not leader.strip() or None in factors:
                continue  # reported by _check_element
            if leader not in joints:
                problems.add(mimic, f"{where} <mimic> names joint {_short(leader)} that does "
                                    f"not exist (joints: {format_names(list(joints))})")
            elif kind not in _MOVABLE_JOINTS:
                problems.add(mimic, f"{where} is {kind} but has a <mimic> (only revolute, "
                                    f"continuous and prismatic joints can mimic another)")
            elif joints[leader].get("type") not in _MOVABLE_JOINTS:
                problems.add(mimic, f"{where} mimics joint {leader!r}, which is "
                                    f"{joints[leader].get('type')}, not movable")
            else:
                mimics[joint_name] = (leader, factors[0][0], factors[1][0])
        if kind in ("revolute", "prismatic"):
            limit = child_elements(elem, "limit")
            if not limit:
                problems.add(elem, f"{where} is {kind} but has no <limit> element (a {kind} "
                                   f"joint needs one, with effort and velocity)")
            else:
                lo, hi = (_floats(limit[0].get(a, "0"), 1) for a in ("lower", "upper"))
                if lo is not None and hi is not None and lo[0] > hi[0]:
                    problems.add(limit[0], f"{where} has invalid limits: lower {lo[0]:g} > "
                                           f"upper {hi[0]:g}")
        axis = child_elements(elem, "axis")
        xyz = _floats(axis[0].get("xyz"), 3) if axis else None
        if kind in _MOVABLE_JOINTS and xyz is not None and not any(xyz):
            problems.add(axis[0], f"{where} has a zero <axis> xyz='0 0 0'")
        ends = []
        for tag in ("parent", "child"):
            ref = child_elements(elem, tag)
            link = ref[0].get("link") if ref else None
            if link is not None and link.strip() and link not in links:
                problems.add(ref[0], f"{where} names {tag} link {_short(link)} that does not "
                                     f"exist (links: {format_names(list(links))})")
                link = None
            ends.append(link if link and link.strip() else None)
        if None not in ends and ends[0] == ends[1]:
            problems.add(ref[0], f"{where} connects link {ends[0]!r} to itself (a kinematic "
                                 f"cycle through links {ends[0]} -> {ends[0]})")
        elif None not in ends:
            edges.append((joint_name, *ends, elem))

    # the graph: one parent per link, no cycles, one root
    parents: dict[str, list[tuple[str, str]]] = {}
    for joint_name, parent, child, _ in edges:
        parents.setdefault(child, []).append((joint_name, parent))
    several = sorted(child for child, ps in parents.items() if len(ps) > 1)
    if several:
        which = "; ".join(f"{c!r} by joints " + ", ".join(repr(j) for j, _ in parents[c])
                          for c in several[:_MAX_NAMES])
        problems.add(None, f"duplicate child link (a link with several parent joints) names "
                           f"{several}: {which}")
    parent = {child: ps[0] for child, ps in parents.items()}
    state: dict[str, int] = {}  # 1: on the current walk, 2: done
    cycles = []
    for link in links:
        walk = []
        while link not in state:
            state[link] = 1
            walk.append(link)
            if link not in parent:
                break
            link = parent[link][1]
        if state.get(link) == 1 and link in parent and walk and link in walk:
            loop = walk[walk.index(link):][::-1]  # parent -> child order
            cycles.append(" -> ".join(loop + [loop[0]]))
        for visited in walk:
            state[visited] = 2
    for cycle in cycles:
        problems.add(None, f"kinematic cycle through links {cycle}")
    mimic = _resolve_mimics(mimics, joints, problems)
    roots = [link for link in links if link not in parent]
    if links and (len(roots) > 1 or (not roots and not cycles)):
        problems.add(None, f"a URDF needs exactly one root link (one that is no joint's "
                           f"child), found {len(roots)}: {roots[:_MAX_NAMES]}")
    problems.raise_if_any(name)
    return Urdf(list(links), parent, joint_type, roots[0],
                 _kinematic_document(root, links, joints, joint_type), mimic,
                 {j: elem.sourceline for j, elem in joints.items()}, root)


#: The children of a ``<joint>`` that pk's chain is built from.
_KINEMATIC_JOINT_CHILDREN = ("origin", "axis", "parent", "child", "limit")


def _kinematic_document(root, links: dict, joints: dict, joint_type: dict[str, str]) -> bytes:
    """The links (name, origin) and joints (type, origin, axis, ends, limits) of the
    validated ``root``, nothing else, normalised where pk departs from the URDF
    specification: a missing ``<axis>`` is (1, 0, 0), not pk's (0, 0, 1); a continuous
    joint has no position limits, where pk would read lower = upper = 0 from its
    ``<limit>``."""
    doc = etree.Element("robot", name=root.get("name") or "robot")
    for link_name, elem in links.items():
        link = etree.SubElement(doc, "link", name=link_name)
        link.extend(copy.deepcopy(e) for e in child_elements(elem, "origin"))
    for joint_name, elem in joints.items():
        joint = etree.SubElement(doc, "joint", name=joint_name, type=joint_type[joint_name])
        for tag in _KINEMATIC_JOINT_CHILDREN:
            joint.extend(copy.deepcopy(e) for e in child_elements(elem, tag))
        if joint_type[joint_name] in _MOVABLE_JOINTS and not child_elements(elem, "axis"):
            etree.SubElement(joint, "axis", xyz="1 0 0")
        if joint_type[joint_name] == "continuous":
            for limit in child_elements(joint, "limit"):
                limit.set("lower", "-inf")
                limit.set("upper", "inf")
    return etree.tostring(doc)


def _resolve_mimics(mimics: dict[str, tuple[str, float, float]], joints: dict,
                    problems: Problems) -> dict[str, Mimic]:
    """Each mimic joint's rule in terms of a joint that is no mimic (a mimic of a mimic
    composes the two); a cycle of mimic joints is a problem."""
    resolved: dict[str, Mimic] = {}
    for joint in mimics:
        multiplier, offset, walk, leader = 1.0, 0.0, [joint], joint
        while leader in mimics:
            leader, m, o = mimics[leader]
            multiplier, offset = multiplier * m, offset + multiplier * o
            if leader in walk:
                loop = walk[walk.index(leader):] + [leader]
                problems.add(joints[joint], f"joint {joint!r} mimics itself through the "
                                            f"mimic joints {' -> '.join(loop)}")
                break
            walk.append(leader)
        else:
            resolved[joint] = Mimic(leader, multiplier, offset)
    return resolved


def check_chain_ends(urdf: Urdf, end_link: str, root_link: str | None,
                      name: str) -> dict[str, Mimic]:
    """ValueError unless ``end_link`` and ``root_link`` (one of its ancestors) make a chain
    with at least one movable joint, and every mimic joint of the chain follows a joint of
    the chain (so one of them is no mimic). Returns the chain's mimic joints."""
    for arg, value in (("end_link", end_link), ("root_link", root_link)):
        if value is not None and value not in urdf.links:
            raise ValueError(f"{name}: {arg} {value!r} is not a link of the URDF; available "
                             f"links: {', '.join(urdf.links)}")
    path = [end_link]  # from end_link up to the URDF root
    while path[-1] in urdf.parent:
        path.append(urdf.parent[path[-1]][1])
    base = urdf.root if root_link is None else root_link
    if base not in path:
        raise ValueError(f"{name}: no path from root_link {base!r} to end_link {end_link!r}: "
                         f"root_link {base!r} is not on the path from the URDF root to "
                         f"end_link; links on that path: {', '.join(reversed(path))}")
    chain = path[:path.index(base)]  # the links whose parent joint is in the chain
    movable = [urdf.parent[link][0] for link in reversed(chain)
               if urdf.joint_type[urdf.parent[link][0]] in _MOVABLE_JOINTS]
    if not movable:
        raise ValueError(f"{name}: the chain from {base!r} to {end_link!r} has no movable "
                         f"joints")
    mimic = {j: urdf.mimic[j] for j in movable if j in urdf.mimic}
    for joint, rule in mimic.items():
        if rule.joint not in movable:
            raise ValueError(
                f"{name}: line {urdf.joint_line[joint]}: joint {joint!r} on the chain from "
                f"{base!r} to {end_link!r} is a mimic joint of {rule.joint!r}, which is not "
                f"on that chain, so the chain's pose would depend on a joint it does not "
                f"have; choose root_link and end_link so that the chain holds "
                f"{rule.joint!r} too, or remove the <mimic> element to make {joint!r} a "
                f"joint of its own")
    return mimic
