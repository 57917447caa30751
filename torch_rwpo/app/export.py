"""Exporting a saved result as a timed joint trajectory, and the trajectories the check runs.

:func:`export_result` is what ``torch-rwpo export RESULT`` does: the result's mean (and
samples) at a duration and rate, with the joint names of the robot the result was made
with, written as CSV, JSON, ROS 2 YAML or MCAP (:mod:`torch_rwpo.export`).
:func:`result_trajectory` makes those trajectories; ``torch-rwpo check`` executes the
trajectories of the same function with the same options, so an exported file and the
check run the same samples (and ``check --trajectory FILE`` executes a file itself).
``duration="auto"`` (``--duration auto``) is the shortest duration at which those
trajectories stay within the robot file's joint velocity limits (:func:`auto_duration`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import torch

from torch_rwpo._checks import check_int, check_positive
from torch_rwpo.export import JointTrajectory, format_of, from_promp, write_trajectory

__all__ = ["AUTO", "DEFAULT_DURATION", "AutoDuration", "auto_duration", "export_destination",
           "export_result", "planned_peaks", "result_robot", "result_trajectory"]

#: Seconds per trajectory of ``export`` and ``check`` unless told otherwise.
DEFAULT_DURATION = 5.0

#: The ``duration`` that asks for the shortest one within the robot's velocity limits.
AUTO = "auto"


@dataclass(frozen=True)
class AutoDuration:
    """The duration :func:`auto_duration` chose and why.

    Attributes
    ----------
    duration : float
        Seconds: :attr:`shortest` rounded up to a whole number of steps at the rate (to a
        whole nanosecond without a rate).
    shortest : float
        Seconds: the shortest duration at which every trajectory is within the limits.
    joint : str
        The joint whose velocity limit binds (reached at :attr:`shortest`).
    ratio : float
        Its peak speed at :attr:`duration` relative to its limit (<= 1).
    limit : float
        Its velocity limit (rad/s, or m/s for a prismatic joint).
    unlimited : tuple of str
        Joints without a velocity limit in the robot file (not constrained).
    n_trajectories : int
        The trajectories scaled for: the mean and the samples.
    """

    duration: float
    shortest: float
    joint: str
    ratio: float
    limit: float
    unlimited: tuple[str, ...]
    n_trajectories: int

    def describe(self, rate: float | None = None) -> str:
        """One line: the duration, the shortest one, the binding joint and its speed."""
        rounded = (f"rounded up to whole steps at {rate:g} Hz" if rate is not None
                   else "rounded up to a whole ns")
        others = (f"; no velocity limit for {', '.join(self.unlimited)}" if self.unlimited
                  else "")
        n = self.n_trajectories - 1
        what = "the mean" + (f" and {n} sample{'s' if n > 1 else ''}" if n else "")
        return (f"duration auto: {self.duration:g} s (the shortest within the robot's "
                f"velocity limits for {what} is "
                f"{self.shortest:.6g} s, {rounded}); binding joint {self.joint} at "
                f"{self.ratio:.1%} of its velocity limit ({self.limit:g}){others}")


def _exported_weights(promp, samples: int, seed: int) -> torch.Tensor:
    """``(1 + samples, N)`` the mean and the weights :func:`from_promp` draws for ``seed``."""
    weights = [promp.mean[None]]
    if samples:
        weights.append(promp.sample_weights(samples,
                                            generator=torch.Generator().manual_seed(seed)))
    return torch.cat(weights).detach()


def planned_peaks(result, *, duration: float, samples: int = 0, seed: int = 0
                  ) -> torch.Tensor:
    """``(1 + samples, 3, n)`` the peak velocity, acceleration and jerk of each joint of the
    trajectories :func:`result_trajectory` makes (the mean and ``samples`` samples of
    ``seed``) over the continuous trajectories of ``duration`` seconds
    (:func:`torch_rwpo.timing.derivative_peaks`): rad/s, rad/s^2, rad/s^3."""
    from torch_rwpo.timing import derivative_peaks

    promp = result.promp
    return derivative_peaks(promp, _exported_weights(promp, samples, seed), duration=duration)


def auto_duration(result, kinematics, *, rate: float | None = None, samples: int = 0,
                  seed: int = 0, argument: str = "samples", path=None) -> AutoDuration:
    """The shortest duration at which the trajectories :func:`result_trajectory` makes
    (the mean and ``samples`` samples of ``seed``) stay within ``kinematics``'
    :attr:`~torch_rwpo.kinematics.Kinematics.velocity_limits`, rounded up to a whole number
    of steps at ``rate`` Hz (to a whole nanosecond without ``rate``). ``argument`` names
    ``samples`` in errors.

    The peaks are those of the continuous trajectories, from the basis' derivatives
    (:func:`torch_rwpo.timing.shortest_duration` with these trajectories' weights), so the
    time stamps of any rate see no larger speed.

    Raises
    ------
    ValueError
        When the robot file gives no velocity limit for any joint (an MJCF file never
        does), naming the joints and the robot file.
    """
    from torch_rwpo._memory import check_memory
    from torch_rwpo.timing import shortest_duration

    promp = result.promp
    if isinstance(samples, int) and not isinstance(samples, bool) and samples < 0:
        raise ValueError(f"{argument} must be >= 0, got {samples}")
    samples = check_int(samples, argument, minimum=0)
    check_memory(2 * (samples + 1) * promp.n_weights * promp.dtype.itemsize, argument,
                 f"{argument} = {samples}: {samples + 1} trajectories' weights")
    limits = kinematics.velocity_limits.to(promp.dtype)
    names = kinematics.joint_names
    if not bool(torch.isfinite(limits).any()):
        raise ValueError(f"duration auto: {path or 'the result'}'s robot file "
                         f"{kinematics.source.path.name} gives no velocity limit for any of "
                         f"its joints ({', '.join(names)}), so there is nothing to scale "
                         f"to; give the duration in seconds")
    if rate is not None:
        rate = check_positive(rate, "rate")
    timing = shortest_duration(promp, velocity=limits,
                               weights=_exported_weights(promp, samples, seed))
    shortest = float(timing.duration)
    duration = (math.ceil(shortest * rate) / rate if rate is not None
                else math.ceil(shortest * 1e9) / 1e9)
    ratios = timing.ratios[:, 0].amax(0)  # (D,) velocity peaks / limits at `shortest`
    joint = int(ratios.argmax())
    return AutoDuration(duration=duration, shortest=shortest, joint=names[joint],
                        ratio=float(ratios[joint]) * shortest / duration,
                        limit=float(limits[joint]),
                        unlimited=tuple(n for n, v in zip(names, limits.tolist(), strict=True)
                                        if math.isinf(v)),
                        n_trajectories=timing.durations.shape[0])

_NO_ROBOT_HINT = ("runs with a [robot] (torch-rwpo demo, or a config with a [robot] table) "
                  "write results that can be checked")


def result_robot(config: dict, path: Path):
    """The :class:`Kinematics` a result's ``config`` was made with, or a ValueError that
    says why the result cannot be executed or exported (``path`` names the result)."""
    from torch_rwpo.kinematics import Kinematics, RobotSource

    if not config:
        raise ValueError(f"{path} was saved without a run configuration, so it names no "
                         f"robot to execute it on; {_NO_ROBOT_HINT}")
    if not config.get("robot"):
        raise ValueError(f"{path} is a joint-space result (its run had no [robot]): there is "
                         f"no robot to execute it on; {_NO_ROBOT_HINT}")
    if not config.get("via_points"):
        raise ValueError(f"{path} has no via points in its configuration (config keys: "
                         f"{', '.join(sorted(config))}); {_NO_ROBOT_HINT}")
    if config.get("robot_source"):
        source = RobotSource.from_dict(config["robot_source"])
    elif config["robot"] == "iiwa14":  # results written before robot_source
        return Kinematics.iiwa14()
    else:
        source = RobotSource("urdf", Path(config["robot"]), config.get("end_link") or "",
                             config.get("root_link"))
    if not source.path.is_file():
        raise ValueError(f"{path}: its robot's {source.format.upper()} file {source.path} is "
                         f"not there any more (moved or deleted?)")
    iiwa = Kinematics.iiwa14()
    if source == iiwa.source:  # with its own home (where the servo gains are tuned)
        return iiwa
    return Kinematics.from_file(source.path, source.end_link, root_link=source.root_link)


def result_trajectory(result, kinematics, *, duration: float | str = DEFAULT_DURATION,
                      rate: float | None = None, samples: int = 0, seed: int = 0,
                      argument: str = "samples", path=None) -> JointTrajectory:
    """The mean of ``result``'s ProMP and ``samples`` trajectories sampled from it, at the
    time stamps of ``duration`` seconds: ``rate`` Hz, or the result's own ``n_steps`` steps
    when ``rate`` is None; samples drawn with ``torch.Generator().manual_seed(seed)``
    (:func:`~torch_rwpo.export.from_promp`).

    Parameters
    ----------
    result : RWPOResult
        An unbatched result of n DoFs.
    kinematics : Kinematics
        Its robot, of n joints: the joint names (and velocity limits).
    duration : float or "auto"
        Seconds, or ``"auto"``: the shortest within the robot's velocity limits for these
        trajectories (:func:`auto_duration`).
    argument : str
        The name of ``samples`` in errors (``"--samples"`` on the command line).
    path : str or Path, optional
        The result's file, named in errors.

    Returns
    -------
    JointTrajectory
        ``(1 + samples, T, n)`` positions, velocities and accelerations.
    """
    from torch_rwpo._memory import check_memory

    promp = result.promp
    if promp.n_dofs != kinematics.n_joints:
        raise ValueError(f"{path or 'result'}: its ProMP has {promp.n_dofs} DoFs but its robot "
                         f"({kinematics.source.path.name}) has {kinematics.n_joints} joints")
    if isinstance(samples, int) and not isinstance(samples, bool) and samples < 0:
        raise ValueError(f"{argument} must be >= 0, got {samples}")
    samples = check_int(samples, argument, minimum=0)
    if duration == AUTO:
        duration = auto_duration(result, kinematics, rate=rate, samples=samples, seed=seed,
                                 argument=argument, path=path).duration
    n_steps = result.n_steps if rate is None else round(duration * rate) + 1
    # a size that cannot fit names the caller's argument, before anything is sampled
    check_memory(4 * (samples + 1) * n_steps * promp.n_dofs * promp.dtype.itemsize, argument,
                 f"{argument} = {samples}: {samples + 1} trajectories of {n_steps} steps")
    return from_promp(promp, duration=duration, joint_names=kinematics.joint_names, rate=rate,
                      n_steps=result.n_steps if rate is None else None, samples=samples,
                      generator=torch.Generator().manual_seed(seed))


def export_destination(path: Path, out, format: str | None) -> tuple[Path, str]:
    """The file (``trajectory.<format>`` next to the result ``path`` by default) and format
    :func:`export_result` writes, checked to be writable before anything is computed."""
    from torch_rwpo.runs.files import check_destination

    if out is None:
        fmt = format_of(path, format or "csv")
        out = path.with_name(f"trajectory.{fmt}")
    else:
        out = Path(out)
        fmt = format_of(out, format)
    check_destination(out, "trajectory")
    return out, fmt


def export_result(path, out=None, *, format: str | None = None,
                  duration: float | str = DEFAULT_DURATION, rate: float | None = None,
                  samples: int = 0, seed: int = 0) -> tuple[Path, JointTrajectory]:
    """Write a saved result's mean (and samples) as a timed joint trajectory file.

    Parameters
    ----------
    path : str or Path
        A result file (:func:`~torch_rwpo.runs.results.save_result`) of a run with a robot.
    out : str or Path, optional
        The file to write; by default ``trajectory.<format>`` next to the result.
    format : {"csv", "json", "yaml", "mcap"}, optional
        By default the suffix of ``out``, or CSV without ``out``.
    duration, rate, samples, seed
        As :func:`result_trajectory`.

    Returns
    -------
    (Path, JointTrajectory)
        The file written and what it holds.

    Raises
    ------
    ValueError
        For a result that names no robot, an unknown format, a rate whose steps do not fill
        the duration; the message names the argument or the file.
    """
    from torch_rwpo.runs.results import load_result

    path = Path(path)
    out, fmt = export_destination(path, out, format)
    loaded = load_result(path)
    kinematics = result_robot(loaded.config, path)
    trajectory = result_trajectory(loaded.result, kinematics, duration=duration, rate=rate,
                                   samples=samples, seed=seed, path=path)
    return write_trajectory(trajectory, out, format=fmt), trajectory
