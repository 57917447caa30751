"""ROS 2 JointTrajectory messages: YAML in ``ros2 topic echo``'s layout read back with PyYAML,
MCAP read back with mcap-ros2-support's decoder and, independently, rosbags' CDR decoder."""

import pytest
import torch
from optional_deps import require

from torch_rwpo.export import (
    MESSAGE_TYPE,
    TOPIC,
    JointTrajectory,
    even_times,
    read_mcap,
    read_yaml,
    to_messages,
    write_mcap,
    write_yaml,
)

yaml = require("yaml", "ros2")

NAMES = ["joint_a1", "joint_a2", "true", "a b"]  # "true" and "a b" need quotes in YAML
ODD = [5e-324, 1e-300, 1e-05, 1e16, -0.0, 0.1, 1 / 3]


def _trajectory(dtype, *, derivatives=True):
    g = torch.Generator().manual_seed(3)
    q = torch.randn(2, 6, 4, generator=g, dtype=torch.float64).to(dtype)
    q.view(-1)[:len(ODD)] = torch.tensor(ODD, dtype=dtype)
    # 1.5 s at 4 Hz: time_from_start crosses whole seconds
    extra = {"velocities": 2 * q, "accelerations": q / 3} if derivatives else {}
    return JointTrajectory(q, joint_names=NAMES, time_ns=even_times(1.25, rate=4.0), **extra)


def _check_messages(messages, traj):
    """``messages`` (dicts or decoded objects) are ``traj``'s, field by field."""
    get = (lambda m, k: m[k]) if isinstance(messages[0], dict) else getattr
    assert len(messages) == traj.n_trajectories
    for s, m in enumerate(messages):
        header = get(m, "header")
        assert get(get(header, "stamp"), "sec") == 0 and get(header, "frame_id") == ""
        assert list(get(m, "joint_names")) == NAMES
        points = get(m, "points")
        assert len(points) == 6
        for k, p in enumerate(points):
            t = get(p, "time_from_start")
            assert get(t, "sec") * 10**9 + get(t, "nanosec") == int(traj.time_ns[k])
            assert 0 <= get(t, "nanosec") < 10**9
            for f in ("positions", "velocities", "accelerations"):
                mine = getattr(traj, f)
                got = torch.tensor(list(get(p, f)), dtype=torch.float64)
                if mine is None:
                    assert got.numel() == 0
                else:
                    assert torch.equal(got, mine[s, k].double())
            assert len(get(p, "effort")) == 0


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("derivatives", [True, False])
def test_yaml_has_the_layout_of_ros2_topic_echo_and_reads_back(tmp_path, dtype, derivatives):
    traj = _trajectory(dtype, derivatives=derivatives)
    path = write_yaml(traj, tmp_path / "t.yaml")
    text = path.read_text()
    assert text.startswith("header:\n  stamp:\n    sec: 0\n    nanosec: 0\n  frame_id: ''\n"
                           "joint_names:\n- joint_a1\n- joint_a2\n- \"true\"\n- \"a b\"\n"
                           "points:\n- positions:\n")
    if dtype == torch.float64:  # exponents as YAML 1.1 floats, which need a "."
        assert text.count("\n  - 5.0e-324\n  - 1.0e-300\n  - 1.0e-05\n  - 1.0e+16\n") == 1
    assert text.count("\n---\n") == 2 and text.endswith("---\n")
    documents = list(yaml.safe_load_all(text))
    documents = [d for d in documents if d is not None]
    assert [set(d) for d in documents] == [{"header", "joint_names", "points"}] * 2
    assert set(documents[0]["points"][0]) == {"positions", "velocities", "accelerations",
                                              "effort", "time_from_start"}
    _check_messages(documents, traj)
    back = read_yaml(path)
    assert torch.equal(back.positions, traj.positions.double())
    assert torch.equal(back.time_ns, traj.time_ns) and back.joint_names == tuple(NAMES)
    assert (back.velocities is None) == (not derivatives)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_mcap_reads_back_bit_identical_with_mcap_ros2(tmp_path, dtype):
    require("mcap_ros2", "ros2")
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    traj = _trajectory(dtype)
    path = write_mcap(traj, tmp_path / "t.mcap")
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        decoded = list(reader.iter_decoded_messages())
    assert {(s.name, s.encoding, c.topic, c.message_encoding) for s, c, _, _ in decoded} == {
        (MESSAGE_TYPE, "ros2msg", TOPIC, "cdr")}
    _check_messages([m for _, _, _, m in decoded], traj)
    back = read_mcap(path)
    for f in ("positions", "velocities", "accelerations"):
        assert torch.equal(getattr(back, f), getattr(traj, f).double())
    assert torch.equal(back.time_ns, traj.time_ns)


def test_mcap_messages_decode_with_rosbags_own_message_definition(tmp_path):
    """The schema written is ROS 2's: rosbags decodes the raw CDR bytes with its built-in
    trajectory_msgs/msg/JointTrajectory (Humble), not with the file's definition."""
    require("mcap_ros2", "ros2")
    require("rosbags", "rosbag")
    from mcap.reader import make_reader
    from rosbags.typesys import Stores, get_typestore

    traj = _trajectory(torch.float64, derivatives=False)
    path = write_mcap(traj, tmp_path / "t.mcap")
    store = get_typestore(Stores.ROS2_HUMBLE)
    with path.open("rb") as f:
        raw = [m.data for _, _, m in make_reader(f).iter_messages()]
    _check_messages([store.deserialize_cdr(r, MESSAGE_TYPE) for r in raw], traj)


def test_messages_are_plain_values():
    traj = _trajectory(torch.float32)
    (m, _) = to_messages(traj)
    assert type(m["points"][0]["positions"][0]) is float
    assert m["points"][5]["time_from_start"] == {"sec": 1, "nanosec": 250_000_000}


def test_readers_refuse_other_files(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1\n")
    with pytest.raises(ValueError, match="bad.yaml is not a YAML file"):
        read_yaml(bad)
    bad.write_text("- 1\n- 2\n")
    with pytest.raises(ValueError, match="must be JointTrajectory messages"):
        read_yaml(bad)
    bad.write_text("header: {}\njoint_names: [a]\n")
    with pytest.raises(ValueError, match="message 0 has no field 'points'"):
        read_yaml(bad)
    text = write_yaml(_trajectory(torch.float64), tmp_path / "t.yaml").read_text()
    bad.write_text(text.replace("joint_a2", "other", 1))  # the two messages disagree
    with pytest.raises(ValueError, match="message 1 has other joint names"):
        read_yaml(bad)
    require("mcap_ros2", "ros2")
    with pytest.raises(ValueError, match="bad.yaml is not a readable MCAP file"):
        read_mcap(bad)
    path = write_mcap(_trajectory(torch.float64), tmp_path / "t.mcap")
    with pytest.raises(ValueError, match="no trajectory_msgs/msg/JointTrajectory messages on "
                       "the topic /other"):
        read_mcap(path, topic="/other")
