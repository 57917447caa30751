"""URDF validation in Kinematics.from_urdf: one test per malformed case, and a seeded fuzz.

Every malformed URDF must raise ValueError (FileNotFoundError for a missing file) with a
one-line message that names the file and the problem; never a raw lxml /
pytorch-kinematics exception, an IndexError or a KeyError. The fuzz feeds mutated copies
of torch_rwpo/robots/iiwa14/iiwa14.urdf and checks that each one either loads into a Kinematics
whose FK is finite and agrees with yourdfpy's FK of the same file (an independent parser)
or is rejected that way.
"""

import contextlib
import copy
import hashlib
import math
import random
import signal
import string
import time
from collections import Counter
from pathlib import Path

import pytest
import pytorch_kinematics as pk
import torch
from lxml import etree
from urdf_reference import yourdfpy_poses

from torch_rwpo import Kinematics
from torch_rwpo.kinematics import IIWA14_URDF

IIWA = IIWA14_URDF.read_text()
END = "iiwa_link_ee"
SUPPORTED = "revolute, continuous, prismatic, fixed"

# the iiwa's joint 3, as written in the file (the anchor of most edits below)
J3 = ('<joint name="iiwa_joint_3" type="revolute">\n'
      '    <parent link="iiwa_link_2"/>\n'
      '    <child link="iiwa_link_3"/>\n'
      '    <origin xyz="0 0 0.2045" rpy="0 0 0"/>\n'
      '    <axis xyz="0 0 1"/>\n'
      '    <limit lower="-2.9670597" upper="2.9670597" effort="176" velocity="1.745329"/>\n'
      '  </joint>')
J3_LINE = IIWA[:IIWA.index(J3)].count("\n") + 1


def edit(old, new, text=IIWA):
    """``text`` with the one occurrence of ``old`` replaced by ``new``."""
    assert text.count(old) == 1, old
    return text.replace(old, new)


def load(tmp_path, text, end_link=END, name="robot.urdf", **kwargs):
    path = tmp_path / name
    path.write_text(text) if isinstance(text, str) else path.write_bytes(text)
    return Kinematics.from_urdf(path, end_link, compile_mode="never", **kwargs)


def rejected(tmp_path, text, *words, end_link=END, **kwargs):
    """Load ``text``; assert a one-line ValueError naming the file and holding ``words``."""
    with pytest.raises(ValueError) as info:
        load(tmp_path, text, end_link, name="bad.urdf", **kwargs)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{tmp_path / 'bad.urdf'}: "), message
    for word in words:
        assert word in message, f"{word!r} not in {message!r}"
    return message


# ------------------------------------------------------------------ the unmodified file


def test_iiwa_still_loads_and_matches_pytorch_kinematics(tmp_path):
    kin = load(tmp_path, IIWA, dtype=torch.float64)
    assert kin.n_joints == 7 and kin.end_link == END and kin.root_link == "iiwa_link_0"
    q = torch.tensor([[0.0] * 7, [0.3, -0.5, 0.7, -1.1, 0.2, 0.9, -0.4]], dtype=torch.float64)
    # iiwa 14 R820 at zero: 0.36 + 0.42 + 0.4 + 0.081 + 0.045 m straight up
    torch.testing.assert_close(kin.position(q[0]), torch.tensor([0.0, 0.0, 1.306],
                                                                dtype=torch.float64))
    reference = pk.build_serial_chain_from_urdf(IIWA14_URDF.read_bytes(), END).to(
        dtype=torch.float64)
    expected = reference.forward_kinematics(q).get_matrix()[:, :3, 3]
    # pk's own chain keeps the offsets rounded to float32; ours has the file's float64
    # numbers (tests/test_kinematics_offsets.py compares them to yourdfpy at 1e-12)
    torch.testing.assert_close(kin.position(q), expected, rtol=0, atol=1e-7)


def test_encoding_declaration_and_bom(tmp_path):
    """pk cannot parse a str that declares its encoding; the loader hands it bytes."""
    text = IIWA.replace('<?xml version="1.0"?>', '<?xml version="1.0" encoding="UTF-8"?>')
    assert load(tmp_path, text).n_joints == 7
    assert load(tmp_path, b"\xef\xbb\xbf" + text.encode()).n_joints == 7


# ------------------------------------------------------------------ files and XML


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(FileNotFoundError, match="URDF file not found: .*nothing.urdf"):
        Kinematics.from_urdf(tmp_path / "nothing.urdf", END)
    with pytest.raises(ValueError, match="URDF file .* is a directory, not a regular file"):
        Kinematics.from_urdf(tmp_path, END)


@pytest.mark.parametrize("fraction", [0.0, 0.1, 0.5, 0.9, 0.999])
def test_truncated_file(tmp_path, fraction):
    data = IIWA.encode()[:int(fraction * len(IIWA))]
    message = rejected(tmp_path, data, "not a well-formed URDF (XML) file", "line")
    if fraction > 0:
        assert "truncated file?" in message


def test_not_well_formed_names_the_line(tmp_path):
    text = edit('<joint name="iiwa_joint_3"', '<joint name="iiwa_joint_3" <')
    rejected(tmp_path, text, f"error at line {J3_LINE}", "not a well-formed")
    message = rejected(tmp_path, IIWA.replace("</link>", "</lnk>", 1), "not a well-formed")
    assert "truncated" not in message  # the error is in the middle of the file


@pytest.mark.parametrize(("data", "words"), [
    (b"", ["Document is empty"]),
    (b"\xff\xfe\x00garbage", ["not a well-formed"]),
    (b"<robot>\x00</robot>", ["not a well-formed"]),
    (b"<mujoco/>", ["root element is <mujoco>, expected <robot>"]),
    (b'<robot name="r"/>', ["no <link> elements"]),
    (b'<robot name="r"><link name="a"/></robot>', ["no <joint> elements"]),
])
def test_not_a_urdf(tmp_path, data, words):
    rejected(tmp_path, data, *words)


def test_entity_declarations_are_rejected(tmp_path):
    text = IIWA.replace('<?xml version="1.0"?>',
                        '<?xml version="1.0"?>\n<!DOCTYPE robot [<!ENTITY z "0 0 1">]>')
    rejected(tmp_path, text, "declares XML entities")


# ------------------------------------------------------------------ joints


def test_unknown_joint_type(tmp_path):
    text = edit('name="iiwa_joint_3" type="revolute"', 'name="iiwa_joint_3" type="spiral"')
    rejected(tmp_path, text, f"line {J3_LINE}: joint 'iiwa_joint_3' has unknown type 'spiral'",
             f"(expected {SUPPORTED})")


@pytest.mark.parametrize("kind", ["floating", "planar"])
def test_unsupported_joint_type(tmp_path, kind):
    text = edit('name="iiwa_joint_3" type="revolute"', f'name="iiwa_joint_3" type="{kind}"')
    rejected(tmp_path, text, f"joint 'iiwa_joint_3' has type '{kind}'", "does not support")


def test_missing_joint_type(tmp_path):
    rejected(tmp_path, edit(' type="revolute">\n    <parent link="iiwa_link_2"/>',
                            '>\n    <parent link="iiwa_link_2"/>'),
             "joint 'iiwa_joint_3' has no 'type' attribute")


def test_missing_parent_link(tmp_path):
    text = edit('<parent link="iiwa_link_2"/>', '<parent link="foo"/>')
    rejected(tmp_path, text, "joint 'iiwa_joint_3' names parent link 'foo' that does not exist",
             "(links: iiwa_link_0, iiwa_link_1")


def test_missing_child_link_and_parent_element(tmp_path):
    rejected(tmp_path, edit('<child link="iiwa_link_3"/>', '<child link="bar"/>'),
             "joint 'iiwa_joint_3' names child link 'bar' that does not exist")
    rejected(tmp_path, edit('<parent link="iiwa_link_2"/>', ''),
             "joint 'iiwa_joint_3' has no <parent> element")
    rejected(tmp_path, edit('<parent link="iiwa_link_2"/>', '<parent/>'),
             "joint 'iiwa_joint_3' <parent> has no 'link' attribute")


def test_kinematic_cycle(tmp_path):
    loop = ('<joint name="back" type="fixed"><parent link="iiwa_link_ee"/>'
            '<child link="iiwa_link_0"/></joint></robot>')
    message = rejected(tmp_path, edit("</robot>", loop), "kinematic cycle through links")
    assert "iiwa_link_ee -> iiwa_link_0 -> iiwa_link_1" in message
    # a two-link cycle beside an intact tree (which alone would load)
    pair = ('<link name="a"/><link name="b"/>'
            '<joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>'
            '<joint name="ba" type="fixed"><parent link="b"/><child link="a"/></joint></robot>')
    message = rejected(tmp_path, edit("</robot>", pair), "kinematic cycle through links")
    assert "a -> b -> a" in message or "b -> a -> b" in message
    assert "root link" not in message  # the root of the arm is still the only root


def test_joint_connecting_a_link_to_itself(tmp_path):
    text = edit('<child link="iiwa_link_3"/>', '<child link="iiwa_link_2"/>')
    rejected(tmp_path, text, f"line {J3_LINE + 2}: joint 'iiwa_joint_3' connects link "
             "'iiwa_link_2' to itself", "kinematic cycle through links iiwa_link_2 -> iiwa_link_2")


def test_swapped_parent_and_child(tmp_path):
    text = edit('<parent link="iiwa_link_2"/>\n    <child link="iiwa_link_3"/>',
                '<parent link="iiwa_link_3"/>\n    <child link="iiwa_link_2"/>')
    rejected(tmp_path, text, "several parent joints", "'iiwa_link_2' by joints "
             "'iiwa_joint_2', 'iiwa_joint_3'", "exactly one root link", "'iiwa_link_3'")


def test_more_than_one_root(tmp_path):
    rejected(tmp_path, edit("</robot>", '<link name="island"/></robot>'),
             "exactly one root link", "found 2: ['iiwa_link_0', 'island']")


@pytest.mark.parametrize(("old", "new", "words"), [
    ('<joint name="iiwa_joint_4"', '<joint name="iiwa_joint_3"',
     ["duplicate joint names ['iiwa_joint_3']", f"at lines {J3_LINE}, "]),
    ('<link name="iiwa_link_5">', '<link name="iiwa_link_4">',
     ["duplicate link names ['iiwa_link_4']"]),
    ('<link name="iiwa_link_5">', '<link>', ["<link> number 6 has no name attribute"]),
    ('<joint name="iiwa_joint_3"', '<joint name=" "', ["<joint> number 3 has an empty name"]),
])
def test_names(tmp_path, old, new, words):
    rejected(tmp_path, edit(old, new), *words)


# ------------------------------------------------------------------ numbers


@pytest.mark.parametrize(("old", "new", "words"), [
    ('<axis xyz="0 0 1"/>\n    <limit lower="-2.9670597" upper="2.9670597" effort="176"',
     '<axis xyz="nan 0 1"/>\n    <limit lower="-2.9670597" upper="2.9670597" effort="176"',
     ["joint 'iiwa_joint_3' <axis> xyz='nan 0 1' is not finite"]),
    ('<origin xyz="0 0 0.2045" rpy="0 0 0"/>', '<origin xyz="1 2" rpy="0 0 0"/>',
     ["joint 'iiwa_joint_3' <origin> xyz='1 2' needs 3 numbers, got 2"]),
    ('<origin xyz="0 0 0.2045" rpy="0 0 0"/>', '<origin xyz="0 0 0.2045" rpy="0 inf 0"/>',
     ["<origin> rpy='0 inf 0' is not finite"]),
    ('<origin xyz="0 0 0.2045" rpy="0 0 0"/>', '<origin xyz="0 0 abc"/>',
     ["<origin> xyz='0 0 abc': 'abc' is not a number"]),
    ('<axis xyz="0 0 1"/>\n    <limit lower="-2.9670597" upper="2.9670597" effort="176"',
     '<axis xyz="0 0 0"/>\n    <limit lower="-2.9670597" upper="2.9670597" effort="176"',
     ["joint 'iiwa_joint_3' has a zero <axis>"]),
    ('<axis xyz="0 0 1"/>\n    <limit lower="-2.9670597" upper="2.9670597" effort="176"',
     '<axis/>\n    <limit lower="-2.9670597" upper="2.9670597" effort="176"',
     ["joint 'iiwa_joint_3' <axis> has no 'xyz' attribute"]),
    ('<origin xyz="0 0 0.2045" rpy="0 0 0"/>',
     '<origin xyz="0 0 0.2045" rpy="0 0 0"/><origin xyz="0 0 1"/>',
     ["joint 'iiwa_joint_3' has 2 <origin> elements, at most one is allowed"]),
])
def test_bad_origin_and_axis(tmp_path, old, new, words):
    rejected(tmp_path, edit(old, new), f"line {J3_LINE + 3}: " if "<origin" in old else
             f"line {J3_LINE + 4}: ", *words)


@pytest.mark.parametrize(("old", "new", "words"), [
    ('lower="-2.9670597" upper="2.9670597" effort="176"',
     'lower="2.9670597" upper="-2.9670597" effort="176"',
     ["joint 'iiwa_joint_3' has invalid limits: lower 2.96706 > upper -2.96706"]),
    ('effort="176" velocity="1.745329"', 'effort="176" velocity="-1"',
     ["<limit> velocity='-1' must be non-negative"]),
    ('effort="176" velocity="1.745329"', 'effort="-176" velocity="1.745329"',
     ["<limit> effort='-176' must be non-negative"]),
    ('effort="176" velocity="1.745329"', 'velocity="1.745329"',
     ["joint 'iiwa_joint_3' <limit> has no 'effort' attribute"]),
    ('lower="-2.9670597" upper="2.9670597"', 'lower="-inf" upper="2.9670597"',
     ["<limit> lower='-inf' is not finite"]),
    ('<limit lower="-2.9670597" upper="2.9670597" effort="176" velocity="1.745329"/>', '',
     ["joint 'iiwa_joint_3' is revolute but has no <limit> element"]),
])
def test_bad_limits(tmp_path, old, new, words):
    line = J3_LINE if new == "" else J3_LINE + 5  # a missing <limit>: the joint's line
    rejected(tmp_path, edit(J3, edit(old, new, J3)), f"line {line}: ", *words)


def test_bad_link_contents(tmp_path):
    rejected(tmp_path, IIWA.replace('<mass value="4"/>', '<mass value="four"/>', 1),
             "link 'iiwa_link_1' <inertial>/<mass> value='four': 'four' is not a number")
    rejected(tmp_path, IIWA.replace('<mass value="4"/>', '<mass value="-4"/>', 1),
             "<mass> value='-4' must be non-negative")
    rejected(tmp_path, IIWA.replace('<mass value="4"/>', '', 1),
             "link 'iiwa_link_1' <inertial> has no <mass> element")
    rejected(tmp_path, IIWA.replace('ixx="0.0192938"', '', 1),
             "<inertial>/<inertia> has no 'ixx' attribute")
    rejected(tmp_path, IIWA.replace('<geometry><sphere radius="0.075"/></geometry>',
                                    '<geometry><sphere radius="0.075"/><box size="1 1 1"/>'
                                    '</geometry>', 1),
             "link 'iiwa_link_1' <visual>[1]/<geometry> must hold exactly one of <box>",
             "found <sphere>, <box>")
    rejected(tmp_path, IIWA.replace('<geometry><sphere radius="0.075"/></geometry>',
                                    '<geometry><cone radius="1"/></geometry>', 1),
             "found <cone>")
    collision = ('<collision>\n      <origin xyz="0 0 0" rpy="0 0 0"/>\n      <geometry>'
                 '<sphere radius="0.075"/>')
    rejected(tmp_path, IIWA.replace(collision, collision.replace("0.075", "0"), 1),
             "link 'iiwa_link_1' <collision>[1]/<geometry>/<sphere> radius='0' must be positive")
    rejected(tmp_path, IIWA.replace('<cylinder radius="0.1" length="0.1575"/>',
                                    '<mesh filename=""/>', 1),
             "link 'iiwa_link_0' <visual>/<geometry>/<mesh> has an empty 'filename' attribute")
    rejected(tmp_path, IIWA.replace('rgba="1.0 0.42 0.04 1"', 'rgba="1 0 0"'),
             "<material>/<color> rgba='1 0 0' needs 4 numbers, got 3")
    rejected(tmp_path, IIWA.replace('<material name="orange"/>', '<material/>', 1),
             "link 'iiwa_link_1' <visual>[1]/<material> has no 'name' attribute")


@pytest.mark.parametrize(("dtype", "loads"), [(torch.float32, False), (torch.float64, True)])
def test_offsets_too_large_for_the_dtype(tmp_path, dtype, loads):
    text = edit('<origin xyz="0 0 0.2045" rpy="0 0 0"/>', '<origin xyz="0 0 1e30"/>')
    if loads:
        # pk rounds offsets to float32 even in a float64 chain
        z = float(load(tmp_path, text, dtype=dtype).position(torch.zeros(7))[2])
        assert z == pytest.approx(1e30, rel=1e-7)
    else:
        rejected(tmp_path, text, "joint 'iiwa_joint_3' has an <origin> xyz of 1e+30 m, too "
                 "large for torch.float32", dtype=dtype)


# ------------------------------------------------------------------ chain ends


def test_no_path_from_the_root_to_the_end_link(tmp_path):
    rejected(tmp_path, IIWA, "no path from root_link 'iiwa_link_5' to end_link 'iiwa_link_3'",
             "links on that path: iiwa_link_0, iiwa_link_1, iiwa_link_2, iiwa_link_3",
             end_link="iiwa_link_3", root_link="iiwa_link_5")
    rejected(tmp_path, IIWA, "end_link 'flange' is not a link of the URDF",
             "available links: iiwa_link_0", end_link="flange")
    rejected(tmp_path, IIWA, "the chain from 'iiwa_link_3' to 'iiwa_link_3' has no movable",
             end_link="iiwa_link_3", root_link="iiwa_link_3")


def test_only_fixed_joints_between_root_and_end(tmp_path):
    text = IIWA.replace(' type="revolute"', ' type="fixed"')
    rejected(tmp_path, text, f"the chain from 'iiwa_link_0' to '{END}' has no movable joints")


def test_pytorch_kinematics_errors_are_wrapped(tmp_path, monkeypatch):
    """A problem that only pk finds (here one it is made to find) is one line too."""
    def broken(*args):
        raise KeyError("a chain pk cannot build")

    monkeypatch.setattr(pk, "build_chain_from_urdf", broken)
    rejected(tmp_path, IIWA, "pytorch-kinematics could not build the chain: KeyError",
             "a chain pk cannot build")


# ------------------------------------------------------------------ URDF semantics


TWO_JOINTS = """<robot name="t">
  <link name="base"/><link name="a"/><link name="tool"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="continuous"><parent link="a"/><child link="tool"/>
    <origin xyz="0 0 1"/><axis xyz="0 1 0"/><limit effort="1" velocity="1"/></joint>
</robot>"""


def test_missing_axis_is_x_and_continuous_joints_are_unlimited(tmp_path):
    """URDF defaults (and MuJoCo's reading): pk alone would turn j1 about z and pin j2 at 0."""
    kin = load(tmp_path, TWO_JOINTS, "tool", dtype=torch.float64)
    lower, upper = kin.joint_limits
    assert lower.tolist() == [-3.0, -math.inf] and upper.tolist() == [3.0, math.inf]
    # about x by +90 deg: the tool 1 m up in a goes to -y
    p = kin.position(torch.tensor([math.pi / 2, 0.7], dtype=torch.float64))
    torch.testing.assert_close(p, torch.tensor([0.0, -1.0, 0.0], dtype=torch.float64))


# ------------------------------------------------------------------ fuzz

GARBAGE = ["", " ", "nan", "inf", "-inf", "NaN NaN NaN", "1e400", "1e39", "-1e300 0 0",
           "3e38 3e38 3e38", "1 2", "1 2 3 4", "0 0 0", "-1", "0", "abc", "0x10", "1,2,3",
           "None", "1e-320", "2 -2", "iiwa_link_0", "iiwa_link_ee", "revolute"]
JOINT_TYPES = ["spiral", "floating", "planar", "fixed", "continuous", "prismatic", "",
               "REVOLUTE", "revolute "]


def _random_text(rng):
    return "".join(rng.choice(string.printable[:94]) for _ in range(rng.randint(1, 12)))


def _elements(tree, tag=None):
    return [e for e in tree.iter(tag) if isinstance(e.tag, str) and e is not tree]


def _attributes(tree):
    return [(e, a) for e in _elements(tree) for a in e.attrib]


def _mutate_tree(rng, tree):
    """Apply one structural mutation to ``tree`` in place; return its name."""
    kind = rng.choice(["delete_element", "delete_attribute", "garbage_value", "swap_parent_child",
                       "rename_link", "rename_link_everywhere", "joint_type", "duplicate_element",
                       "move_element"])
    if kind == "delete_element":
        elem = rng.choice(_elements(tree))
        elem.getparent().remove(elem)
    elif kind == "delete_attribute":
        elem, attr = rng.choice(_attributes(tree))
        del elem.attrib[attr]
    elif kind == "garbage_value":
        elem, attr = rng.choice(_attributes(tree))
        value = elem.get(attr).split()
        options = GARBAGE + [_random_text(rng), " ".join(value[:-1]), " ".join(value * 2)]
        elem.set(attr, rng.choice(options))
    elif kind == "swap_parent_child":
        joint = rng.choice(_elements(tree, "joint"))
        parent, child = joint.find("parent"), joint.find("child")
        if parent is not None and child is not None:  # (an earlier mutation may delete one)
            a, b = parent.get("link", ""), child.get("link", "")
            parent.set("link", b)
            child.set("link", a)
    elif kind in ("rename_link", "rename_link_everywhere"):
        link = rng.choice(_elements(tree, "link"))
        old, new = link.get("name", ""), rng.choice([_random_text(rng), "iiwa_link_0", "x"])
        link.set("name", new)
        if kind == "rename_link_everywhere":
            for ref in _elements(tree):
                if ref.tag in ("parent", "child") and ref.get("link") == old:
                    ref.set("link", new)
    elif kind == "joint_type":
        rng.choice(_elements(tree, "joint")).set("type", rng.choice(JOINT_TYPES))
    elif kind == "duplicate_element":
        elem = rng.choice(_elements(tree))
        elem.addnext(copy.deepcopy(elem))
    elif kind == "move_element":
        elem, target = rng.choice(_elements(tree)), rng.choice(_elements(tree) + [tree])
        if elem is not target and elem not in target.iterancestors():
            target.append(elem)
    return kind


def mutants(n, seed):
    """``n`` deterministic ``(kind, data)`` mutants of the iiwa URDF."""
    rng = random.Random(seed)
    base = IIWA.encode()
    tree = etree.fromstring(base)
    for _ in range(n):
        roll = rng.random()
        if roll < 0.15:
            yield "truncate", base[:rng.randrange(len(base))]
        elif roll < 0.22:
            data = bytearray(base)
            for _ in range(rng.randint(1, 3)):
                data[rng.randrange(len(data))] = rng.randrange(256)
            yield "byte_noise", bytes(data)
        else:
            mutant = copy.deepcopy(tree)
            kinds = [_mutate_tree(rng, mutant) for _ in range(1 if roll < 0.85 else 3)]
            yield kinds[0] if len(kinds) == 1 else "combined", etree.tostring(mutant)


def _check_loaded(kin, path, generator):
    """FK of a few configurations is finite and equals yourdfpy's FK of the same file (its
    own parser: a file misread by our loader is caught, which pytorch-kinematics run on
    the chain we built could not)."""
    lower, upper = kin.joint_limits
    lo = torch.where(lower.isfinite(), lower, -math.pi).clamp(-math.pi, math.pi)
    hi = torch.where(upper.isfinite(), upper, math.pi).clamp(-math.pi, math.pi)
    u = torch.rand(3, kin.n_joints, generator=generator, dtype=kin.dtype)
    q = torch.cat([torch.zeros(1, kin.n_joints), kin.home[None], lo + (hi - lo) * u])
    p, (pos, quat) = kin.position(q), kin.pose(q)
    torch.testing.assert_close(pos, p)
    assert bool(torch.isfinite(p).all() & torch.isfinite(quat).all())
    assert bool(torch.isfinite(kin.jacobian(q)).all())
    expected, _ = yourdfpy_poses(path, END, kin.joint_names, q.double().numpy(),
                                 kin.root_link)
    scale = 1.0 + float(abs(expected).max())  # float32: ulps of the largest coordinate
    torch.testing.assert_close(p.double(), torch.from_numpy(expected), rtol=0,
                               atol=1e-5 * scale)


class Hang(BaseException):
    """Raised by :func:`time_limit`; a BaseException, so no ``except Exception`` hides it."""


@contextlib.contextmanager
def time_limit(seconds):
    """Raise :class:`Hang` in the block after ``seconds`` (where SIGALRM exists)."""
    if not hasattr(signal, "SIGALRM"):
        yield
        return

    def hang(signum, frame):
        raise Hang(f"took more than {seconds} s")

    previous = signal.signal(signal.SIGALRM, hang)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def test_fuzz_mutated_iiwa(tmp_path, generator):
    n = 300
    results = {}  # sha of the mutant -> "loaded" / "rejected"
    stats = Counter()
    failures = []
    slowest = 0.0
    start = time.perf_counter()
    for i, (kind, data) in enumerate(mutants(n, seed=20180607)):
        key = hashlib.sha256(data).hexdigest()
        if key in results:
            stats[kind, results[key]] += 1
            continue
        path = tmp_path / f"mutant_{i}.urdf"
        path.write_bytes(data)
        t0 = time.perf_counter()
        try:
            with time_limit(120.0):  # a hang guard, not a timing: a loaded machine took 7.6 s
                kin = Kinematics.from_urdf(path, END, compile_mode="never")
                _check_loaded(kin, path, generator)
            outcome = "loaded"
        except ValueError as err:
            outcome = "rejected"
            message = str(err)
            if "\n" in message or not message.startswith(f"{path}: "):
                failures.append((i, kind, "message", message[:300]))
        except (Exception, Hang) as err:  # the failures this test looks for
            outcome = "failed"
            failures.append((i, kind, type(err).__name__, str(err)[:300]))
        slowest = max(slowest, time.perf_counter() - t0)
        results[key] = outcome
        stats[kind, outcome] += 1
        path.unlink()
    elapsed = time.perf_counter() - start
    loaded = sum(v for (_, o), v in stats.items() if o == "loaded")
    rejected_ = sum(v for (_, o), v in stats.items() if o == "rejected")
    print(f"\nfuzz: {n} mutants ({len(results)} distinct), {loaded} loaded, {rejected_} "
          f"rejected, {elapsed:.1f} s, slowest {slowest * 1e3:.0f} ms")
    for (kind, outcome), count in sorted(stats.items()):
        print(f"  {kind:24s} {outcome:8s} {count}")
    assert not failures, failures[:10]
    # the mutations exercise both outcomes, and every kind of mutation is rejected sometimes
    assert loaded >= 20 and rejected_ >= 100
    assert {kind for kind, outcome in stats if outcome == "rejected"} == {
        kind for kind, _ in stats}


# ---------------------------------------------------------------------- the generic test chain
# (tests/conftest.py: GENERIC_URDF)
def test_truncated_file_and_another_root_element(tmp_path):
    path = tmp_path / "truncated.urdf"
    path.write_text(IIWA14_URDF.read_text()[:3000])
    with pytest.raises(ValueError, match="not a well-formed URDF"):
        Kinematics.from_urdf(path, "iiwa_link_ee")
    path.write_text("<mujoco/>")
    with pytest.raises(ValueError, match="expected <robot>"):
        Kinematics.from_urdf(path, "iiwa_link_ee")


def test_unknown_links_list_the_available_links(generic_urdf):
    with pytest.raises(ValueError, match="end_link 'flange' is not a link.*base, a, b, c"):
        Kinematics.from_urdf(generic_urdf, "flange")
    with pytest.raises(ValueError, match="root_link 'world' is not a link.*tool, side"):
        Kinematics.from_urdf(generic_urdf, "tool", root_link="world")
    with pytest.raises(ValueError, match="root_link 'side' is not on the path.*base, a, b"):
        Kinematics.from_urdf(generic_urdf, "tool", root_link="side")


@pytest.mark.parametrize(("old", "new", "message"), [
    ('type="continuous"', 'type="floating"', "joint 'j3' has type 'floating'"),
    ('name="j2"', 'name="j1"', "duplicate joint names \\['j1'\\]"),
    ('lower="-2" upper="2"', 'lower="2" upper="-2"', "joint 'j1' has invalid limits"),
    ('<link name="tool"/>',
     '<link name="tool"><collision><geometry><sphere radius="-1"/></geometry></collision>'
     '</link>', "link 'tool' <collision>/<geometry>/<sphere> radius='-1' must be positive"),
    ('<joint name="j1" type="revolute">', '<joint type="revolute">',
     "<joint> number 1 has no name attribute"),
    ('<link name="side"/>', '<link name="side"/><link name="island"/>',
     "exactly one root link.*'island'"),
    ("</robot>", '<joint name="loop" type="fixed"><parent link="side"/><child link="a"/>'
     "</joint></robot>", "several parent joints\\) names \\['a'\\]"),
    ('<limit lower="-0.3" upper="0.3" effort="1" velocity="1"/>', "",
     "joint 'j2' is prismatic but has no <limit> element"),
])
def test_invalid_urdf(generic_urdf, old, new, message):
    text = generic_urdf.read_text()
    assert old in text
    path = generic_urdf.with_name("bad.urdf")
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(ValueError, match=message):
        Kinematics.from_urdf(path, "tool")


# ---------------------------------------------------------------------- descriptions as they ship

# the iiwa's joint 3 as a mimic of joint 2 (the <axis> line is unique to joint 3)
J3_AXIS = ('<axis xyz="0 0 1"/>\n    <limit lower="-2.9670597" upper="2.9670597" effort="176"')


def as_mimic(rule):
    """The iiwa with joint 3 a mimic joint: ``rule`` is the <mimic> element."""
    return edit(J3, edit(J3_AXIS, J3_AXIS.replace("/>\n", f"/>{rule}\n", 1), J3))


def test_non_kinematic_elements_are_ignored_and_pk_stays_quiet(tmp_path, capfd):
    """Transmissions (ROS 1 and 2 syntax, with words where pk's parser expects numbers),
    gazebo and ros2_control blocks, unknown elements inside links and joints, and meshes
    that are not there: the kinematics are the file's, and nothing is printed."""
    extras = """
  <transmission name="t1"><type>transmission_interface/SimpleTransmission</type>
    <joint name="iiwa_joint_1"><hardwareInterface>PositionJointInterface</hardwareInterface>
    </joint><actuator name="m1"><mechanicalReduction>reduction</mechanicalReduction></actuator>
  </transmission>
  <transmission name="t2" type="pr2_mechanism_model/SimpleTransmission"><joint name="x"/>
    <mechanicalReduction>1</mechanicalReduction></transmission>
  <gazebo reference="iiwa_link_1"><material>Gazebo/Orange</material></gazebo>
  <gazebo><plugin name="p" filename="libgazebo_ros_control.so"/></gazebo>
  <ros2_control name="r" type="system"><hardware><plugin>x/Y</plugin></hardware></ros2_control>
</robot>"""
    text = edit("</robot>", extras)
    text = text.replace('<geometry><sphere radius="0.075"/></geometry>',
                        '<geometry><mesh filename="package://nowhere/m.dae" scale="1 1 1"/>'
                        '</geometry>', 1)
    text = edit(J3, J3.replace("</joint>", "<foo bar='1'/><calibration rising='0.1'/></joint>"),
                text)
    capfd.readouterr()
    kin = load(tmp_path, text, dtype=torch.float64)
    assert capfd.readouterr() == ("", "")
    plain = load(tmp_path, IIWA, dtype=torch.float64)
    q = torch.tensor([0.3, -0.5, 0.7, -1.1, 0.2, 0.9, -0.4], dtype=torch.float64)
    torch.testing.assert_close(kin.position(q), plain.position(q), rtol=0, atol=0)
    # pk's own parser fails on such a transmission, which is why it never sees one
    with pytest.raises(Exception, match="could not convert string to float"):
        pk.build_serial_chain_from_urdf(text.encode(), END)


def test_mimic_joint_on_the_chain_follows_its_leader(tmp_path):
    kin = load(tmp_path, as_mimic('<mimic joint="iiwa_joint_2" multiplier="-0.5" '
                                  'offset="0.2"/>'), dtype=torch.float64)
    assert kin.n_joints == 6 and "iiwa_joint_3" not in kin.joint_names
    assert kin.mimic == {"iiwa_joint_3": ("iiwa_joint_2", -0.5, 0.2)}
    plain = load(tmp_path, IIWA, dtype=torch.float64)
    q6 = torch.tensor([[0.3, -0.5, -1.1, 0.2, 0.9, -0.4], [0.0, 1.2, 0.4, -0.3, 0.1, 0.2]],
                      dtype=torch.float64)
    q7 = torch.cat([q6[:, :2], -0.5 * q6[:, 1:2] + 0.2, q6[:, 2:]], 1)
    torch.testing.assert_close(kin.position(q6), plain.position(q7), rtol=0, atol=1e-15)
    torch.testing.assert_close(kin.pose(q6)[1], plain.pose(q7)[1], rtol=0, atol=1e-15)
    # the Jacobian is the derivative with the mimic rule (chain rule), for both backends
    jac = torch.autograd.functional.jacobian(kin.position, q6[1])
    torch.testing.assert_close(kin.jacobian(q6[1]), jac, rtol=0, atol=1e-12)
    pk_kin = load(tmp_path, as_mimic('<mimic joint="iiwa_joint_2" multiplier="-0.5" '
                                     'offset="0.2"/>'), dtype=torch.float64, backend="pk")
    torch.testing.assert_close(pk_kin.position(q6), kin.position(q6), rtol=0, atol=1e-12)
    torch.testing.assert_close(pk_kin.jacobian(q6), kin.jacobian(q6), rtol=0, atol=1e-10)
    # joint 2's limits narrow so that joint 3 = -0.5 q2 + 0.2 stays within +-2.967 (it
    # does for every q2 in +-2.094: nothing to narrow), IK reaches within them
    torch.testing.assert_close(kin.lower[1], plain.lower[1])
    target = kin.position(q6[1])
    assert float(kin.inverse(target).error) < 1e-6


def test_mimic_limits_narrow_the_leader(tmp_path):
    kin = load(tmp_path, as_mimic('<mimic joint="iiwa_joint_2" multiplier="2"/>'))
    # joint 3 (+-2.967) = 2 q2 -> q2 within +-1.4835, inside joint 2's own +-2.094
    assert kin.lower[1].item() == pytest.approx(-2.9670597 / 2)
    assert kin.upper[1].item() == pytest.approx(2.9670597 / 2)


def test_mimic_of_a_mimic_composes(tmp_path):
    text = as_mimic('<mimic joint="iiwa_joint_2" multiplier="2" offset="0.1"/>')
    j4_axis = ('<axis xyz="0 -1 0"/>\n    <limit lower="-2.0943951" upper="2.0943951" '
               'effort="176"')
    j4 = text[text.index('<joint name="iiwa_joint_4"'):]
    j4 = j4[:j4.index("</joint>")]
    text = edit(j4, edit(j4_axis, j4_axis.replace(
        "/>\n", '/><mimic joint="iiwa_joint_3" multiplier="-1" offset="0.3"/>\n', 1), j4),
                text)
    kin = load(tmp_path, text)
    assert kin.mimic["iiwa_joint_4"] == pytest.approx(("iiwa_joint_2", -2.0, 0.2))  # -(2q+.1)+.3


@pytest.mark.parametrize(("rule", "line", "words"), [
    ('<mimic joint="nothing"/>', J3_LINE + 4,
     ["joint 'iiwa_joint_3' <mimic> names joint 'nothing' that does not exist (joints: "]),
    ('<mimic joint="iiwa_joint_2" multiplier="two"/>', J3_LINE + 4,
     ["<mimic> multiplier='two': 'two' is not a number"]),
    ('<mimic/>', J3_LINE + 4, ["joint 'iiwa_joint_3' <mimic> has no 'joint' attribute"]),
    ('<mimic joint="iiwa_joint_3"/>', J3_LINE,
     ["joint 'iiwa_joint_3' mimics itself through the mimic joints iiwa_joint_3 -> "
      "iiwa_joint_3"]),
    ('<mimic joint="iiwa_joint_ee"/>', J3_LINE + 4,
     ["joint 'iiwa_joint_3' mimics joint 'iiwa_joint_ee', which is fixed, not movable"]),
])
def test_bad_mimic(tmp_path, rule, line, words):
    rejected(tmp_path, as_mimic(rule), f"line {line}: ", *words)


def test_mimic_off_the_chain_is_ignored_and_a_missing_leader_refused(tmp_path):
    """A gripper finger that mimics another: off the chain to the flange it changes nothing;
    a chain to the mimic finger alone would depend on a joint it does not have."""
    fingers = """
  <link name="finger_a"/><link name="finger_b"/>
  <joint name="finger_joint_a" type="prismatic"><parent link="iiwa_link_ee"/>
    <child link="finger_a"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" effort="10" velocity="0.2"/></joint>
  <joint name="finger_joint_b" type="prismatic"><parent link="iiwa_link_ee"/>
    <child link="finger_b"/><axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.04" effort="10" velocity="0.2"/>
    <mimic joint="finger_joint_a"/></joint>
</robot>"""
    text = edit("</robot>", fingers)
    kin = load(tmp_path, text)
    assert kin.n_joints == 7 and kin.mimic == {}
    line = text[:text.index('<joint name="finger_joint_b"')].count("\n") + 1
    rejected(tmp_path, text, f"line {line}: joint 'finger_joint_b' on the chain from "
             "'iiwa_link_0' to 'finger_b' is a mimic joint of 'finger_joint_a', which is not "
             "on that chain", "remove the <mimic> element", end_link="finger_b")
    assert load(tmp_path, text, "finger_a").n_joints == 8


def test_continuous_joint_without_limit_and_prismatic_joint(generic_urdf):
    """GENERIC_URDF's j3 is continuous with no <limit> at all, its j2 prismatic."""
    kin = Kinematics.from_urdf(generic_urdf, "tool", dtype=torch.float64)
    assert kin.joint_names == ["j1", "j2", "j3"]
    assert kin.lower.tolist() == [-2.0, -0.3, -math.inf]
    assert kin.upper.tolist() == [2.0, 0.3, math.inf]
    assert kin.home.tolist() == [0.0, 0.0, 0.0]


# ------------------------------------------------------------------ velocity and effort limits
# KUKA LBR iiwa 14 R820 data sheet: maximum joint speeds (deg/s) and torques (N m), A1..A7
IIWA14_PUBLISHED_SPEEDS_DEG = [85.0, 85.0, 100.0, 75.0, 130.0, 135.0, 135.0]
IIWA14_PUBLISHED_TORQUES = [320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0]
ROBOTS = Path(__file__).parent / "data" / "robots"
ROBOT_ENDS = {"panda_like.urdf": "panda_hand_tcp", "ur5e_like.urdf": "tool0"}


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_iiwa14_velocity_and_effort_limits_are_the_published_ones(dtype):
    kin = Kinematics.iiwa14(dtype=dtype, compile_mode="never")
    speeds = torch.rad2deg(kin.velocity_limits.double())
    assert kin.velocity_limits.dtype == dtype and kin.velocity_limits.shape == (7,)
    # the URDF writes rad/s to 1e-6 (1.483530 for 85 deg/s): 6e-5 deg/s at most
    torch.testing.assert_close(speeds, torch.tensor(IIWA14_PUBLISHED_SPEEDS_DEG,
                                                    dtype=torch.float64), rtol=0, atol=1e-4)
    torch.testing.assert_close(kin.effort_limits.double(),
                               torch.tensor(IIWA14_PUBLISHED_TORQUES, dtype=torch.float64))


@pytest.mark.parametrize("robot", ["panda_like.urdf", "ur5e_like.urdf"])
def test_velocity_limits_equal_the_files_limit_elements(robot):
    # the reference: every chain joint's <limit velocity= effort=> read with lxml
    path = ROBOTS / robot
    root = etree.parse(str(path)).getroot()
    kin = Kinematics.from_urdf(path, ROBOT_ENDS[robot], compile_mode="never",
                               dtype=torch.float64)
    limits = {j.get("name"): j.find("limit") for j in root.findall("joint")}

    def read(name: str, attr: str) -> float:  # no <limit> (ur5e's continuous wrist 3): none
        return math.inf if limits[name] is None else float(limits[name].get(attr))

    expected = [read(n, "velocity") for n in kin.joint_names]
    effort = [read(n, "effort") for n in kin.joint_names]
    assert kin.velocity_limits.tolist() == expected and kin.effort_limits.tolist() == effort
    assert (robot == "ur5e_like.urdf") == math.isinf(expected[-1])


def test_velocity_limits_of_mimics_zero_and_mjcf(tmp_path):
    # joint 3 (1.745329 rad/s) = 2 q2: q2 at most 0.8726645 rad/s, below its own 1.48353
    kin = load(tmp_path, as_mimic('<mimic joint="iiwa_joint_2" multiplier="2"/>'))
    assert kin.velocity_limits[1].item() == pytest.approx(1.745329 / 2)
    assert kin.velocity_limits[0].item() == pytest.approx(1.48353)
    # velocity="0" means unspecified: no limit
    kin = load(tmp_path, edit('effort="176" velocity="1.745329"',
                              'effort="176" velocity="0"'))
    assert math.isinf(kin.velocity_limits[2].item()) and kin.effort_limits[2].item() == 176
    # MJCF has no joint velocity limits
    gen3 = Kinematics.from_file(ROBOTS / "gen3_like.xml", "pinch", compile_mode="never")
    assert torch.isinf(gen3.velocity_limits).all() and gen3.velocity_limits.shape == (7,)
