"""Robot sources: telling URDF from MJCF, and the record a result file carries."""

from pathlib import Path

import pytest

from torch_rwpo.kinematics import IIWA14_URDF, Kinematics, RobotSource, description_format

DATA = Path(__file__).parent / "data" / "robots"


@pytest.mark.parametrize(("name", "text", "expected"), [
    ("a.urdf", '<?xml version="1.0"?>\n<!-- c -->\n<robot name="r"/>', "urdf"),
    ("a.xml", "<robot/>", "urdf"),  # the root element decides, not the suffix
    ("a.urdf", "<mujoco/>", "mjcf"),
    ("a.xml", "<mujoco model='m'><worldbody/></mujoco>", "mjcf"),
    ("a.urdf", "<robot", "urdf"),  # unreadable: the suffix, so the URDF reader reports it
    ("a.xml", "", "mjcf"),
])
def test_description_format(tmp_path, name, text, expected):
    path = tmp_path / name
    path.write_text(text)
    assert description_format(path) == expected


def test_description_format_refuses_what_it_cannot_tell(tmp_path):
    (tmp_path / "a.sdf").write_text("<sdf version='1.9'/>")
    with pytest.raises(ValueError, match="a.sdf: not a robot description: its root element "
                       "is <sdf>, expected <robot> \\(URDF\\) or <mujoco> \\(MJCF\\)"):
        description_format(tmp_path / "a.sdf")
    (tmp_path / "b.txt").write_text("hello")
    with pytest.raises(ValueError, match="it is not readable as XML"):
        description_format(tmp_path / "b.txt")
    with pytest.raises(FileNotFoundError, match="robot description file not found"):
        description_format(tmp_path / "none.urdf")


def test_kinematics_carry_their_source_and_it_round_trips():
    kin = Kinematics.iiwa14()
    assert kin.source == RobotSource("urdf", IIWA14_URDF, "iiwa_link_ee")
    assert RobotSource.from_dict(kin.source.to_dict()) == kin.source
    arm = Kinematics.from_file(DATA / "ur5e_like.urdf", "tool0", root_link="base_link")
    assert arm.source.to_dict() == {"format": "urdf",
                                    "path": str((DATA / "ur5e_like.urdf").resolve()),
                                    "end_link": "tool0", "root_link": "base_link"}


def test_bad_sources():
    with pytest.raises(ValueError, match="format must be one of \\['urdf', 'mjcf'\\]"):
        RobotSource("sdf", "a.sdf", "tool")
    with pytest.raises(TypeError, match="end_link must be a link name"):
        RobotSource("urdf", "a.urdf", None)
    with pytest.raises(ValueError, match="missing: path, end_link"):
        RobotSource.from_dict({"format": "urdf"})
    with pytest.raises(ValueError, match="must be a dict"):
        RobotSource.from_dict("iiwa14")
