"""ROS 2 ``trajectory_msgs/msg/JointTrajectory`` messages: YAML and MCAP files.

Each of a :class:`~torch_rwpo.export.trajectory.JointTrajectory`'s S trajectories is one
message: a zero header, the joint names, and one ``JointTrajectoryPoint`` per time stamp
with its positions, velocities and accelerations (empty lists where not known), an empty
effort and ``time_from_start`` ``{sec, nanosec}``.

- YAML (:func:`write_yaml`): the messages in the layout ``ros2 topic echo`` prints, one
  document each, separated by ``---``; floats are written as Python's shortest
  round-trip representation, so a YAML parser reads back the same float64 values.
- MCAP (:func:`write_mcap`, the extra ``ros2``: ``mcap`` and ``mcap-ros2-support``): the
  messages in order on the topic :data:`TOPIC`, CDR-encoded with the message definition
  :data:`MESSAGE_DEFINITION` (the ``ros2msg`` schema, as ``ros2 bag record`` stores it), so
  that ``ros2 bag play`` or any MCAP reader decodes them.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import torch

from torch_rwpo.export.trajectory import JointTrajectory

__all__ = ["MESSAGE_DEFINITION", "MESSAGE_TYPE", "TOPIC", "from_messages", "read_mcap",
           "read_yaml", "to_messages", "write_mcap", "write_yaml", "yaml_text"]

#: The ROS 2 message type of every message.
MESSAGE_TYPE = "trajectory_msgs/msg/JointTrajectory"

#: The topic of the messages in an MCAP file.
TOPIC = "/joint_trajectory"

_SEPARATOR = "=" * 80

#: ``trajectory_msgs/msg/JointTrajectory`` and the definitions it uses (ROS 2 Humble), as
#: one ``ros2msg`` schema text.
MESSAGE_DEFINITION = f"""\
std_msgs/Header header
string[] joint_names
trajectory_msgs/JointTrajectoryPoint[] points
{_SEPARATOR}
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
{_SEPARATOR}
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
{_SEPARATOR}
MSG: trajectory_msgs/JointTrajectoryPoint
float64[] positions
float64[] velocities
float64[] accelerations
float64[] effort
builtin_interfaces/Duration time_from_start
{_SEPARATOR}
MSG: builtin_interfaces/Duration
int32 sec
uint32 nanosec
"""

_FIELDS = ("positions", "velocities", "accelerations")


def to_messages(trajectory: JointTrajectory) -> list[dict]:
    """The S messages of ``trajectory`` as nested dicts of plain Python values (the field
    names of the ROS 2 message; floats, ints, strings and lists)."""
    if not isinstance(trajectory, JointTrajectory):
        raise TypeError(f"trajectory must be a JointTrajectory, got "
                        f"{type(trajectory).__name__}")
    stamps = [{"sec": t // 1_000_000_000, "nanosec": t % 1_000_000_000}
              for t in trajectory.time_ns.tolist()]
    values = {f: getattr(trajectory, f) for f in _FIELDS}
    lists = {f: None if v is None else v.to(torch.float64).tolist() for f, v in values.items()}
    messages = []
    for s in range(trajectory.n_trajectories):
        points = [{**{f: [] if lists[f] is None else lists[f][s][k] for f in _FIELDS},
                   "effort": [], "time_from_start": stamp} for k, stamp in enumerate(stamps)]
        messages.append({"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
                         "joint_names": list(trajectory.joint_names), "points": points})
    return messages


def from_messages(messages, where: str = "messages") -> JointTrajectory:
    """The trajectory of messages that :func:`to_messages` made (dicts, or decoded
    objects with the same attributes): the same joint names and time stamps in each.

    Raises
    ------
    ValueError
        Naming ``where``: no messages, messages that disagree in joints or time stamps,
        or missing fields.
    """
    messages = list(messages)
    if not messages:
        raise ValueError(f"{where}: no JointTrajectory messages")
    names, times, values = None, None, {f: [] for f in _FIELDS}
    for i, message in enumerate(messages):
        msg_names = [str(n) for n in _field(message, "joint_names", where, i)]
        points = list(_field(message, "points", where, i))
        stamps = [_stamp(_field(p, "time_from_start", where, i), where, i) for p in points]
        if names is None:
            names, times = msg_names, stamps
        elif msg_names != names or stamps != times:
            raise ValueError(f"{where}: message {i} has other joint names or time stamps "
                             f"than message 0: each trajectory must share them")
        for f in _FIELDS:
            rows = [list(_field(p, f, where, i)) for p in points]
            values[f].append(rows if all(rows) else None)
    known = {}
    for f in _FIELDS:
        if any(v is None for v in values[f]) and f != "positions":
            known[f] = None
            continue
        if any(v is None for v in values[f]):
            raise ValueError(f"{where}: a point without positions")
        known[f] = torch.tensor(values[f], dtype=torch.float64)
    return JointTrajectory(known["positions"], joint_names=names, time_ns=times,
                           velocities=known["velocities"],
                           accelerations=known["accelerations"])


def _field(message, name: str, where: str, i: int):
    value = message.get(name) if isinstance(message, dict) else getattr(message, name, None)
    if value is None:
        raise ValueError(f"{where}: message {i} has no field {name!r}")
    return value


def _stamp(duration, where: str, i: int) -> int:
    sec, nanosec = _field(duration, "sec", where, i), _field(duration, "nanosec", where, i)
    if not all(isinstance(v, int) and not isinstance(v, bool) for v in (sec, nanosec)):
        raise ValueError(f"{where}: message {i}: time_from_start must have integer sec and "
                         f"nanosec, got {sec!r} and {nanosec!r}")
    return sec * 1_000_000_000 + nanosec


# ------------------------------------------------------------------------------ YAML
_PLAIN = re.compile(r"[A-Za-z_][A-Za-z0-9_./-]*\Z")
_RESERVED = {"y", "yes", "n", "no", "true", "false", "on", "off", "null"}


def _yaml_str(s: str) -> str:
    """A YAML scalar for ``s``: plain where that reads back as the same string, else a
    double-quoted (JSON) string."""
    if _PLAIN.match(s) and s.lower() not in _RESERVED:
        return s
    return json.dumps(s)


def _yaml_float(x: float) -> str:
    """The shortest representation that reads back as ``x``, as a YAML 1.1 float: YAML
    parsers read ``1e-05`` as a string, ``1.0e-05`` as the float."""
    text = repr(x)
    mantissa, e, exponent = text.partition("e")
    if e and "." not in mantissa:
        text = f"{mantissa}.0e{exponent}"
    return text


def _yaml_document(message: dict) -> list[str]:
    lines = ["header:", "  stamp:", "    sec: 0", "    nanosec: 0", "  frame_id: ''",
             "joint_names:", *(f"- {_yaml_str(n)}" for n in message["joint_names"]),
             "points:"]
    for point in message["points"]:
        first = True
        for field in (*_FIELDS, "effort"):
            key = ("- " if first else "  ") + field + ":"
            first = False
            if not point[field]:
                lines.append(f"{key} []")
                continue
            lines.append(key)
            lines.extend(f"  - {_yaml_float(x)}" for x in point[field])
        t = point["time_from_start"]
        lines += ["  time_from_start:", f"    sec: {t['sec']}", f"    nanosec: {t['nanosec']}"]
    return lines


def yaml_text(trajectory: JointTrajectory) -> str:
    """The messages of ``trajectory`` as ``ros2 topic echo`` prints them: one YAML document
    per trajectory, each followed by a line ``---``."""
    return "".join("\n".join([*_yaml_document(m), "---"]) + "\n"
                   for m in to_messages(trajectory))


def write_yaml(trajectory: JointTrajectory, path) -> Path:
    """Write :func:`yaml_text` of ``trajectory`` to ``path`` (atomically); returns it."""
    from torch_rwpo.runs.files import atomic_write

    text = yaml_text(trajectory).encode()
    return atomic_write(Path(path), lambda f: f.write(text))


def read_yaml(path) -> JointTrajectory:
    """Read a file of :func:`write_yaml` (or the output of ``ros2 topic echo`` of
    JointTrajectory messages) with PyYAML's safe loader.

    Raises
    ------
    ImportError
        Without PyYAML.
    ValueError
        Naming the file: not YAML, or not JointTrajectory messages (:func:`from_messages`).
    """
    try:
        import yaml
    except ImportError as err:
        raise ImportError("reading YAML needs PyYAML: pip install pyyaml") from err
    path = Path(path)
    try:
        documents = [d for d in yaml.safe_load_all(path.read_text()) if d is not None]
    except yaml.YAMLError as err:
        raise ValueError(f"{path} is not a YAML file: {str(err).splitlines()[0]}") from err
    if not all(isinstance(d, dict) for d in documents):
        raise ValueError(f"{path}: its YAML documents must be JointTrajectory messages "
                         f"(mappings)")
    return from_messages(documents, str(path))


# ------------------------------------------------------------------------------ MCAP
def _require_mcap():
    try:
        import mcap_ros2.decoder
        import mcap_ros2.writer
    except ImportError as err:
        raise ImportError(f"MCAP files need mcap and mcap-ros2-support ({err}): pip install "
                          f"'torch-rwpo[ros2]'") from err
    return mcap_ros2


def write_mcap(trajectory: JointTrajectory, path) -> Path:
    """Write ``trajectory``'s messages to the MCAP file ``path`` (atomically): the ``ros2``
    profile, one CDR message per trajectory on :data:`TOPIC`, logged at 0, 1, 2, ... ns.

    Raises
    ------
    ImportError
        Without the extra ``ros2``.
    """
    mcap_ros2 = _require_mcap()
    from torch_rwpo.runs.files import atomic_write

    messages = to_messages(trajectory)

    def write(f):
        writer = mcap_ros2.writer.Writer(f)
        schema = writer.register_msgdef(MESSAGE_TYPE, MESSAGE_DEFINITION)
        for i, message in enumerate(messages):
            writer.write_message(TOPIC, schema, message, log_time=i, publish_time=i)
        writer.finish()

    return atomic_write(Path(path), write)


def read_mcap(path, *, topic: str = TOPIC) -> JointTrajectory:
    """Read the JointTrajectory messages of ``topic`` from an MCAP file, decoded by
    ``mcap-ros2-support``'s decoder, in their order of logging.

    Raises
    ------
    ImportError
        Without the extra ``ros2``.
    ValueError
        Naming the file: not an MCAP file, or no JointTrajectory messages on ``topic``.
    """
    mcap_ros2 = _require_mcap()
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    path = Path(path)
    try:
        with path.open("rb") as f:
            reader = make_reader(f, decoder_factories=[mcap_ros2.decoder.DecoderFactory()])
            decoded = [m for schema, _, _, m in reader.iter_decoded_messages(
                topics=[topic], log_time_order=True) if schema.name == MESSAGE_TYPE]
    except McapError as err:
        raise ValueError(f"{path} is not a readable MCAP file: {err}") from err
    if not decoded:
        raise ValueError(f"{path} has no {MESSAGE_TYPE} messages on the topic {topic}")
    return from_messages(decoded, str(path))
