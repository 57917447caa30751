"""ROS bags, written here with rosbags in rosbag2 (sqlite3 and MCAP storage) and ROS 1
layouts: sensor_msgs/JointState topics read back by joint name, with their stamps."""

import numpy as np
import pytest
import torch
from optional_deps import require

from torch_rwpo.data.rosbag import bag_paths, read_rosbag

require("rosbags", "rosbag")
from rosbags.rosbag1 import Writer as Writer1  # noqa: E402
from rosbags.rosbag2 import StoragePlugin, Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

JOINTS = ["joint_1", "joint_2", "joint_3"]


def _joint_state(store, stamp_ns, names, position):
    t = store.types
    stamp = t["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)
    header = (t["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id="")
              if "seq" in t["std_msgs/msg/Header"].__dataclass_fields__ else
              t["std_msgs/msg/Header"](stamp=stamp, frame_id=""))
    n = len(names)
    return t["sensor_msgs/msg/JointState"](
        header=header, name=list(names), position=np.asarray(position, dtype=np.float64),
        velocity=np.zeros(n), effort=np.zeros(n))


def write_bag(path, n=20, *, kind="sqlite3", seed=0, start_ns=1_700_000_000_123_456_789,
              gripper=True, order=None, extra_topic=True):
    """A bag with /joint_states (3 joints, every 10 ms; the names in ``order``, default
    reversed, to test selection by name), interleaved gripper-only JointStates on the same
    topic, and a /chatter String topic. Returns the (n, 3) positions in JOINTS order and
    the stamps (ns)."""
    rng = np.random.default_rng(seed)
    q = rng.standard_normal((n, 3))
    stamps = start_ns + 10_000_000 * np.arange(n)
    order = order or JOINTS[::-1]
    if kind == "ros1":
        store = get_typestore(Stores.ROS1_NOETIC)
        writer, serialize = Writer1(path), store.serialize_ros1
    else:
        store = get_typestore(Stores.ROS2_HUMBLE)
        plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
        writer, serialize = Writer(path, version=9, storage_plugin=plugin), store.serialize_cdr
    with writer:
        js = writer.add_connection("/joint_states", "sensor_msgs/msg/JointState",
                                   typestore=store)
        chatter = (writer.add_connection("/chatter", "std_msgs/msg/String", typestore=store)
                   if extra_topic else None)
        for k in range(n):
            pos = [q[k, JOINTS.index(j)] for j in order]
            writer.write(js, int(stamps[k]) + 1000,
                         serialize(_joint_state(store, int(stamps[k]), order, pos),
                                   "sensor_msgs/msg/JointState"))
            if gripper:
                writer.write(js, int(stamps[k]) + 2000,
                             serialize(_joint_state(store, int(stamps[k]) + 1, ["finger"],
                                                    [0.01]), "sensor_msgs/msg/JointState"))
        if chatter is not None:
            writer.write(chatter, int(stamps[0]), serialize(
                store.types["std_msgs/msg/String"](data="hi"), "std_msgs/msg/String"))
    return q, stamps


@pytest.mark.parametrize("kind", ["sqlite3", "mcap", "ros1"])
def test_joint_states_round_trip_by_name_with_stamps(tmp_path, kind):
    path = tmp_path / ("demo.bag" if kind == "ros1" else "demo")
    q, stamps = write_bag(path, kind=kind)
    demos = read_rosbag(path, joints=JOINTS, dtype=torch.float64)
    assert len(demos) == 1 and demos.names == JOINTS
    assert torch.equal(demos.trajectories[0], torch.from_numpy(q))  # bit-identical
    sec = (stamps // 10**9) + 1e-9 * (stamps % 10**9)
    np.testing.assert_allclose(demos.times[0].numpy(), sec - sec[0], rtol=0, atol=1e-9)
    assert demos.metadata == {"topic": "/joint_states", "skipped": [20]}  # the gripper's
    # by default the joints of the first message, in its order
    first = read_rosbag(path, dtype=torch.float64)
    assert first.names == JOINTS[::-1]
    assert torch.equal(first.trajectories[0], torch.from_numpy(q[:, ::-1].copy()))


def test_a_folder_of_bags_gives_one_demonstration_each(tmp_path):
    written = [write_bag(tmp_path / f"run_{i}", n=10 + i, seed=i) for i in range(3)]
    write_bag(tmp_path / "old.bag", n=7, kind="ros1", seed=9)
    (tmp_path / "notes.txt").write_text("not a bag")
    assert [p.name for p in bag_paths(tmp_path)] == ["old.bag", "run_0", "run_1", "run_2"]
    demos = read_rosbag(tmp_path, joints=JOINTS, dtype=torch.float64)
    assert demos.episodes == ["old.bag", "run_0", "run_1", "run_2"]
    assert [y.shape[0] for y in demos.trajectories] == [7, 10, 11, 12]
    assert torch.equal(demos.trajectories[2], torch.from_numpy(written[1][0]))
    listed = read_rosbag([tmp_path / "run_2", tmp_path / "run_0"], joints=JOINTS)
    assert listed.episodes == ["run_2", "run_0"]


def test_malformed_bags_name_the_bag_and_the_topic(tmp_path):
    path = tmp_path / "demo"
    write_bag(path)
    with pytest.raises(ValueError, match=r"demo: no topic '/arm/joint_states' \(it has "
                                         r"\['/chatter', '/joint_states'\]\)"):
        read_rosbag(path, "/arm/joint_states")
    with pytest.raises(ValueError, match=r"demo: topic '/chatter' has type "
                                         r"std_msgs/msg/String, not sensor_msgs/msg/JointState"):
        read_rosbag(path, "/chatter")
    with pytest.raises(ValueError, match=r"no message on '/joint_states' has the joints "
                                         r"\['joint_1', 'elbow'\]"):
        read_rosbag(path, joints=["joint_1", "elbow"])
    with pytest.raises(TypeError, match="joints must be a list of distinct joint names"):
        read_rosbag(path, joints=["joint_1", "joint_1"])
    with pytest.raises(FileNotFoundError, match="bag not found"):
        read_rosbag(tmp_path / "gone")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match=r"empty: no bags in it"):
        read_rosbag(tmp_path / "empty")
    (tmp_path / "broken.bag").write_bytes(b"#ROSBAG V2.0\nnot really")
    with pytest.raises(ValueError, match=r"broken.bag: not a readable bag"):
        read_rosbag(tmp_path / "broken.bag")


def test_nan_positions_are_refused_with_the_step(tmp_path):
    store = get_typestore(Stores.ROS2_HUMBLE)
    bad = tmp_path / "bad"
    with Writer(bad, version=9) as writer:
        c = writer.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=store)
        for k in range(4):
            pos = [0.0, float("nan") if k == 2 else 0.1, 0.2]
            writer.write(c, 10**9 * (k + 1), store.serialize_cdr(
                _joint_state(store, 10**9 * (k + 1), JOINTS, pos),
                "sensor_msgs/msg/JointState"))
    with pytest.raises(ValueError, match=r"bad: /joint_states holds 1 non-finite values .* "
                                         r"at step 2, dimension 1"):
        read_rosbag(bad)
