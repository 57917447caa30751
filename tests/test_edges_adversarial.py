"""Adversarial inputs at the edges of the public API (issue 25): values that gave silent
wrong answers, sizes that failed in the allocator, files that gave raw tracebacks.

Each test reproduces one case of the audit with its exact input and asserts the exact
error type, that the message names the argument, or that the answer is now right against
an independent reference. docs/errors.md lists them.
"""

from __future__ import annotations

import re
import warnings

import pytest
import torch

from torch_rwpo import RWPO, ProMP, ViaPoint
from torch_rwpo.objectives import Penalties


def _demos(n=5, steps=30, dtype=torch.float32, offset=0.0):
    t = torch.linspace(0, 1, steps, dtype=dtype)[:, None]
    return [torch.cat([t, t**2], -1) + 0.01 * i + offset for i in range(n)]


# ------------------------------------------------------------------ case 3: huge costs
@pytest.mark.parametrize("scale", [1e30, 1e38])
def test_a_float32_cost_scaled_by_1e30_is_optimised_like_the_unscaled_one(scale):
    # the relative temperature divided by std(costs), whose variance overflowed float32
    # (1e60): every reward weight was equal and the mean stayed 0.22 away (unscaled: 1e-7)
    promp = ProMP(2, 5).fit(_demos())
    via = ViaPoint(torch.tensor([0.5, 0.6]))

    def run(k):
        opt = RWPO(promp, [lambda traj: k * via(traj)], samples=60, n_steps=30,
                   relevance="uniform", generator=torch.Generator().manual_seed(0))
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # and nothing to warn about
            return float(via(opt.run(40).promp.mean_trajectory(30)))

    assert run(1.0) < 1e-4
    assert run(scale) < 1e-4


def test_relative_reward_weights_are_invariant_to_the_scale_of_the_costs():
    from torch_rwpo.rwr import reward_weights

    costs = torch.tensor([0.3, 0.1, 0.7, 0.2])
    reference = torch.softmax(-2.0 * costs.double() / costs.double().std(), 0)
    for scale in (1.0, 1e30, 1e38, 1e-30):
        got = reward_weights(costs * scale, 2.0, temperature="relative")
        torch.testing.assert_close(got.double(), reference, rtol=1e-5, atol=1e-7)


def test_reward_weights_warn_about_non_finite_costs():
    from torch_rwpo.rwr import reward_weights

    with pytest.warns(RuntimeWarning, match=r"costs hold 1 NaN/Inf entries \(of 3, "
                                            r"torch.float32\)"):
        reward_weights(torch.tensor([1.0, float("inf"), 2.0]), 1.0)


# ------------------------------------------------------------------ case 5: penalty maps
def test_a_penalty_map_that_drops_the_time_axis_is_refused_naming_map():
    # length and jerk were measured across the samples: one number added to every cost
    penalties = Penalties(length=1, map=lambda t: t[..., -1, :])
    with pytest.raises(ValueError, match=r"Penalties.map must map trajectories \(\.\.\., T, "
                                         r"D\) = \(5, 30, 2\) to \(\.\.\., T, P\) = \(5, 30, "
                                         r"P\).*got \(5, 2\)"):
        penalties(torch.zeros(5, 30, 2))
    promp = ProMP(2, 5).fit(_demos())
    with pytest.raises(ValueError, match=r"Penalties.map must map .* got \(2, 2\)"):
        RWPO(promp, [ViaPoint(torch.tensor([0.5, 0.6]))], n_steps=30, penalties=penalties)


def test_a_penalty_map_that_keeps_the_steps_is_accepted():
    penalties = Penalties(length=1, map=lambda t: 2 * t[..., :1])
    traj = torch.linspace(0, 1, 30)[:, None].expand(30, 2)
    torch.testing.assert_close(penalties(traj), torch.tensor(2.0))  # 2 * the path of x


# ------------------------------------------------------------------ case 6: fingerprints
def test_the_probes_are_the_mean_two_directions_and_20_samples_at_1_2_3_std():
    # docs/guarantees.md: 64 probe trajectories, the mean, the mean moved by one and two of
    # the task's standard deviations along two directions, and 20 at each of 1, 2 and 3
    # prior standard deviations per weight; read back as weights by least squares
    from torch_rwpo.runs.fingerprint import probe_trajectories

    promp = ProMP(2, 5, dtype=torch.float64).fit(_demos(dtype=torch.float64))
    task_variance = torch.diagonal(promp.cov).mean()[None]  # (*batch, 1): RWPO's
    psi = promp.basis(30)
    probes = probe_trajectories(promp, psi, task_variance)
    assert probes.shape == (64, 30, 2)
    w = torch.linalg.lstsq(psi.expand(64, -1, -1), probes).solution  # (64, K, D)
    w = w.mT.reshape(64, -1)  # DoF-major (64, D*K)
    torch.testing.assert_close(w[0], promp.mean, rtol=0, atol=1e-12)
    moved = w[1:4] - promp.mean
    torch.testing.assert_close(moved[2], 2 * moved[0], rtol=0, atol=1e-12)  # one direction
    task_sd = task_variance.sqrt()
    cosine = torch.nn.functional.cosine_similarity(moved[0], moved[1], dim=0)
    assert abs(float(cosine)) < 0.9  # another direction, twice as far
    # |sd * direction| ~ sd * sqrt(N), N = 10 (measured 0.67 and 0.84 of it)
    assert 0.5 < float(moved[0].norm() / (task_sd * 10 ** 0.5)) < 2.0
    assert 0.5 < float(moved[1].norm() / (2 * task_sd * 10 ** 0.5)) < 2.0
    z = ((w[4:] - promp.mean) / torch.diagonal(promp.cov).sqrt()).reshape(3, 20, -1)
    rms = z.square().mean((1, 2)).sqrt()  # per radius: 200 normal draws (0.96, 1.76, 2.90)
    torch.testing.assert_close(rms, torch.tensor([1.0, 2.0, 3.0], dtype=torch.float64),
                               rtol=0.2, atol=0)


def test_an_obstacle_moved_just_above_the_old_probes_is_refused_on_resume(tmp_path):
    # the fingerprint saw a user objective through 4 fixed trajectories: an obstacle moved
    # between two heights above all four resumed the run silently
    from torch_rwpo.runs.fingerprint import probe_trajectories

    promp = ProMP(2, 5).fit(_demos())
    via = ViaPoint(torch.tensor([0.5, 0.6]))

    def build(height):
        def obstacle(traj):  # a via point and a ceiling at `height`
            return via(traj) + 10 * torch.relu(traj[..., 1] - height).amax(-1)
        return RWPO(promp, [obstacle], samples=20, n_steps=30, relevance="uniform",
                    generator=torch.Generator().manual_seed(0))

    opt = build(0.0)
    probes = probe_trajectories(promp, opt.basis, opt._weight_variance)
    old, new = float(probes[:4, ..., 1].amax()), float(probes[..., 1].amax())
    assert new > old + 0.01  # the wider probes reach above the old ones
    low, high = old + 0.25 * (new - old), old + 0.5 * (new - old)
    path = tmp_path / "run.ckpt"
    build(low).run(2, checkpoint=path)
    with pytest.raises(ValueError, match=r"written by another run: what objectives\[0\] "
                                         r"\('objective 0'\) computes differs"):
        build(high).run(3, checkpoint=path, resume=True)
    assert build(low).run(3, checkpoint=path, resume=True).iterations == 3


# ------------------------------------------------------------------ case 7: large offsets
def _offset_run(dtype, offset):
    from torch_rwpo.diagnostics import PrecisionWarning

    demos = [d.double() + offset for d in _demos(dtype=torch.float64)]
    promp = ProMP(2, 5, dtype=dtype).fit([d.to(dtype) for d in demos])
    target = (torch.tensor([0.5, 0.6], dtype=torch.float64) + offset).to(dtype)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        RWPO(promp, [ViaPoint(target)], n_steps=30, relevance="uniform")
    return [str(w.message) for w in caught if issubclass(w.category, PrecisionWarning)]


def test_float32_data_offset_by_1e7_warns_that_it_cannot_resolve_the_tolerance():
    # the report said a via point reached (distance 0.0) that was 0.22 away in float64:
    # float32's spacing at 1e7 is 1, above the tolerance (~0.03)
    (message,) = _offset_run(torch.float32, 1e7)
    assert message.startswith("torch.float32 cannot resolve the distances of 'via point")
    assert "coordinates reach 1e+07" in message and "float64" in message
    # docs/errors.md's numbers: float32's eps * 1e7 = 1.19 against the report's tolerance
    # (1% of the task's extent: 0.028 in float64; in float32 at 1e7 the extent is itself
    # rounded, 0.03-0.05 depending on the order of the sums), over 10 times its tenth
    found = re.search(r"rounds them to about 1\.19, more than 0\.1 times its tolerance "
                      r"([0-9.]+),", message)
    assert found and 0.02 < float(found.group(1)) < 0.06, message
    assert "centre the demonstrations and targets" in message


@pytest.mark.parametrize("dtype, offset", [(torch.float64, 1e7), (torch.float32, 10.0)])
def test_data_the_dtype_resolves_does_not_warn(dtype, offset):
    assert _offset_run(dtype, offset) == []


# ------------------------------------------------------------------ sizes
def _promp3():
    t = torch.linspace(0, 1, 30)[:, None]
    return ProMP(3, 5).fit([torch.cat([t, t**2, t], -1) + 0.01 * i for i in range(5)])


SIZES = [  # (call, argument named on TooLarge, message start); they failed in the allocator
    (lambda p: p.sample_weights(10**11), "n_samples",
     r"n_samples = 100000000000: 100000000000 samples of N = 15 weights"),
    (lambda p: p.mean_trajectory(10**11), "n_steps",
     r"n_steps = 100000000000: trajectories \(100000000000, 3\)"),
    (lambda p: p.cov_trajectory(10**9), "n_steps",
     r"n_steps = 1000000000: the covariances \(1000000000, 3, 3\)"),
    (lambda p: p.log_prob(torch.zeros(10**5, 3)), "y",
     r"y of T = 100000 steps: the \(300000, 300000\) float64 covariance"),
    (lambda p: p.sample(10**11, 10), "n_samples", r"n_samples = 100000000000"),
]


@pytest.mark.parametrize("call, argument, message", SIZES)
def test_sizes_that_cannot_fit_are_refused_naming_the_argument(call, argument, message):
    from torch_rwpo._memory import TooLarge

    with pytest.raises(TooLarge, match=message + r".* would need [\d.]+ [kMGTP]?B, more "
                                                 r"than the [\d.]+ [kMGTP]?B of") as info:
        call(_promp3())
    assert info.value.argument == argument and isinstance(info.value, ValueError)


def test_sizes_that_fit_are_computed():
    p = _promp3()
    assert p.sample_weights(7).shape == (7, 15) and p.cov_trajectory(11).shape == (11, 3, 3)
    assert p.mean_trajectory(13).shape == (13, 3) and p.log_prob(torch.zeros(4, 3)).shape == ()


def test_the_address_space_limit_is_honoured(monkeypatch):
    # `ulimit -v` (RLIMIT_AS) was ignored: only the physical memory was compared
    import resource

    from torch_rwpo import _memory as M

    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    monkeypatch.setattr(resource, "getrlimit", lambda what: (
        (M._virtual_size() + 10**9, hard)
        if what == resource.RLIMIT_AS else (soft, hard)))
    left = M.address_space_left()
    assert 0.9e9 < left <= 1e9  # 1 GB beyond what the process maps now
    assert M.memory_limit() == left
    with pytest.raises(M.TooLarge, match=r"n_samples = 100000000: .* would need 12 GB, more "
                                         r"than the [\d.]+ [MG]B of address space left to "
                                         r"this process \(its ulimit -v, RLIMIT_AS\)"):
        _promp3().sample_weights(10**8)  # 12 GB: fits this machine, not the limit


# ------------------------------------------------------------------ raw errors: files
def _demo_arrays():
    import numpy as np

    t = np.linspace(0, 1, 30)[:, None]
    return {f"d{i}": np.concatenate([t, t**2], -1) + 0.01 * i for i in range(3)}


@pytest.mark.parametrize("compressed", [False, True])
@pytest.mark.parametrize("damage", ["truncated", "flipped byte"])
def test_a_damaged_npz_is_one_line_naming_the_file(tmp_path, damage, compressed):
    # a BadZipFile traceback before
    import numpy as np

    from torch_rwpo.demos import load_demos

    good = tmp_path / "good.npz"
    (np.savez_compressed if compressed else np.savez)(good, **_demo_arrays())
    raw = bytearray(good.read_bytes())
    if damage == "truncated":
        raw = raw[:len(raw) // 2]
    else:
        raw[120] ^= 0xFF  # inside the first member's data: its CRC no longer matches
    bad = tmp_path / "bad.npz"
    bad.write_bytes(bytes(raw))
    assert len(load_demos(good)) == 3
    with pytest.raises(ValueError, match=r"^bad.npz: not a readable .npz demonstrations file "
                                         r"\((BadZipFile|error): ") as info:
        load_demos(bad)
    assert "\n" not in str(info.value)


def test_a_npy_whose_header_claims_1e10_rows_is_refused_before_allocating(tmp_path):
    # a 200-byte file gave a MemoryError traceback (numpy allocated what the header said)
    from numpy.lib import format as npy

    from torch_rwpo.demos import load_demos

    path = tmp_path / "huge.npy"
    with path.open("wb") as fh:
        npy.write_array_header_1_0(fh, {"descr": "<f8", "fortran_order": False,
                                        "shape": (10**10, 3)})
        fh.write(bytes(72))
    assert path.stat().st_size == 200
    with pytest.raises(ValueError, match=r"^huge.npy: its header claims an array of shape "
                                         r"\(10000000000, 3\) \(float64, 240,000,000,000 "
                                         r"bytes\), but the file holds 72 bytes after the "
                                         r"header: a truncated or damaged file$"):
        load_demos(path)


def test_a_npz_member_whose_header_lies_is_refused_naming_it(tmp_path):
    import zipfile

    from numpy.lib import format as npy

    from torch_rwpo.demos import load_demos

    path = tmp_path / "lies.npz"
    with zipfile.ZipFile(path, "w") as archive, archive.open("d0.npy", "w") as fh:
        npy.write_array_header_1_0(fh, {"descr": "<f8", "fortran_order": False,
                                        "shape": (10**10, 3)})
    with pytest.raises(ValueError, match=r"^lies.npz: d0.npy: its header claims an array of "
                                         r"shape \(10000000000, 3\)"):
        load_demos(path)


def test_finite_1e300_in_float32_demos_is_reported_as_overflowing_float32(tmp_path):
    # it said "must be finite, but 1 entries are NaN/Inf" of a finite file
    import numpy as np

    from torch_rwpo.demos import load_demos

    demos = np.stack(list(_demo_arrays().values()))
    demos[1, 3, 0] = 1e300
    np.save(tmp_path / "big.npy", demos)
    with pytest.raises(ValueError, match=r"^big.npy: demo 1 holds values up to 1e\+300, which "
                                         r"overflow torch.float32 \(largest 3.4e\+38\): load "
                                         r"them as float64"):
        load_demos(tmp_path / "big.npy", dtype=torch.float32)
    loaded = load_demos(tmp_path / "big.npy", dtype=torch.float64)
    assert float(loaded[1][3, 0]) == 1e300
    demos[1, 3, 0] = np.inf  # a non-finite file is still called so
    np.save(tmp_path / "inf.npy", demos)
    with pytest.raises(ValueError, match=r"inf.npy: demo 1 must be finite, but 1 entries are "
                                         r"NaN/Inf \(first at index \(3, 0\)\)"):
        load_demos(tmp_path / "inf.npy")


# ------------------------------------------------------------------ raw errors: the API
def test_a_batched_via_point_with_an_unbatched_promp_is_refused_naming_it():
    # it failed inside diagnostics.task_scale with expand's message
    with pytest.raises(ValueError, match=r"objective 'via point \(batch \(2,\)\)': its target "
                                         r"has shape \(\*batch, P\) = \(2, 3\), whose batch "
                                         r"dims \(2,\) do not fit the ProMP's batch_shape "
                                         r"\(\): give one target \(3,\)"):
        RWPO(_promp3(), [ViaPoint(torch.randn(2, 3))])
    batched = ProMP(3, 5, batch_shape=(3,)).fit(_demos_3d())
    RWPO(batched, [ViaPoint(torch.randn(3, 3)), ViaPoint(torch.randn(1, 3)),
                   ViaPoint(torch.randn(3))], n_steps=20)  # per task, broadcast, shared
    with pytest.raises(ValueError, match=r"batch dims \(2,\) do not fit the ProMP's "
                                         r"batch_shape \(3,\): give one target per task "
                                         r"\(3, 3\) or one for all \(3,\)"):
        RWPO(batched, [ViaPoint(torch.randn(2, 3))])


def _demos_3d():
    t = torch.linspace(0, 1, 30)[:, None]
    return [torch.cat([t, t**2, t], -1) + 0.01 * i for i in range(5)]


def test_condition_with_a_y_batch_that_does_not_broadcast_is_refused_naming_y():
    # a raw "The size of tensor a (2) must match the size of tensor b (3)" before
    batched = ProMP(3, 5, batch_shape=(3,)).fit(_demos_3d())
    with pytest.raises(ValueError, match=r"y must have shape \(\*batch, M, D\) with batch dims "
                                         r"that broadcast with the ProMP's batch_shape \(3,\), "
                                         r"got \(2, 1, 3\)"):
        batched.condition([0.5], torch.zeros(2, 1, 3))
    assert batched.condition([0.5], torch.zeros(4, 3, 1, 3)).batch_shape == (4, 3)


def test_a_pcc_chunk_beyond_its_samples_is_the_samples():
    # PCCRelevance(samples=100, chunk=10**9) was refused blaming samples / n_steps, though
    # PCC evaluates at most its samples at once
    from torch_rwpo._memory import TooLarge
    from torch_rwpo.relevance import PCCRelevance

    assert PCCRelevance(samples=100, chunk=10**9).chunk_for(1) == 100
    opt = RWPO(_promp3(), [ViaPoint(torch.tensor([0.5, 0.2, 0.5]))], n_steps=20,
               relevance=PCCRelevance(samples=100, chunk=10**9))
    assert opt.compute_relevances(opt.promp.mean, torch.ones(15)).shape == (1, 15)
    with pytest.raises(TooLarge, match=r"^chunk = 1000000000: an RWPO iteration") as info:
        RWPO(_promp3(), [ViaPoint(torch.tensor([0.5, 0.2, 0.5]))],
             relevance=PCCRelevance(samples=10**9, chunk=10**9))
    assert info.value.argument == "chunk"


def test_refine_mean_names_a_non_differentiable_objective():
    # autograd's "element 0 of tensors does not require grad" before; and an objective
    # that is not differentiable beside one that is was silently ignored
    from torch_rwpo.refine import refine_mean

    promp = ProMP(2, 5, dtype=torch.float64).fit(_demos(dtype=torch.float64))
    via = ViaPoint(torch.tensor([0.3, 0.2], dtype=torch.float64))
    for objectives in ([lambda traj: via(traj).detach()],
                       [via, lambda traj: via(traj).detach()]):
        with pytest.raises(ValueError, match=rf"objective 'objective {len(objectives) - 1}' is "
                                             r"not differentiable: its costs do not depend on "
                                             r"the trajectory through autograd"):
            refine_mean(promp, objectives, n_steps=20)
    assert float(refine_mean(promp, [via], n_steps=20).after[0]) < 1e-6


# ------------------------------------------------------------------ raw errors: MuJoCo, CLI
def test_execute_blames_the_number_of_trajectories_where_one_would_fit():
    from optional_deps import require

    require("mujoco", "sim")
    from torch_rwpo import sim
    from torch_rwpo._memory import TooLarge

    many = torch.zeros(1, 5, 7).expand(10**6, 5, 7)  # a view: nothing allocated
    with pytest.raises(TooLarge, match=r"^traj of 1,000,000 trajectories: .* \(duration = 2 "
                                       r"s\) would need") as info:
        sim.execute(many, duration=2.0)
    assert info.value.argument == "traj"


def test_check_with_a_billion_samples_is_refused_naming_samples(tmp_path, capsys):
    # `torch-rwpo check --samples 1000000000` failed in the allocator
    from optional_deps import require

    require("mujoco", "sim")
    from torch_rwpo.app.cli import main
    from torch_rwpo.runs.results import save_result

    joints = [torch.zeros(10, 7, dtype=torch.float64) + 0.01 * i for i in range(3)]
    promp = ProMP(7, 3, cov_floor=1e-2, dtype=torch.float64).fit(joints)
    result = RWPO(promp, [ViaPoint(torch.zeros(7, dtype=torch.float64))], samples=4,
                  n_steps=10, relevance="uniform").run(1)
    save_result(result, tmp_path / "r.pt", config={"robot": "iiwa14",
                                                  "via_points": [[0.0, 0.0, 1.0]]})
    assert main(["check", str(tmp_path / "r.pt"), "--samples", "1000000000"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("torch-rwpo: error: --samples = 1000000000: 1000000001 "
                          "trajectories of 10 steps would need") and "Traceback" not in err
    assert main(["check", str(tmp_path / "r.pt"), "--samples", "-1"]) == 1
    assert "--samples must be >= 0, got -1" in capsys.readouterr().err


def test_the_cli_reports_damaged_and_lying_demonstration_files_in_one_line(tmp_path, capsys):
    # `torch-rwpo run` printed a BadZipFile traceback, or a MemoryError one
    import numpy as np
    from numpy.lib import format as npy

    from torch_rwpo.app.cli import main

    np.savez(tmp_path / "demos.npz", **_demo_arrays())
    raw = (tmp_path / "demos.npz").read_bytes()
    (tmp_path / "demos.npz").write_bytes(raw[:len(raw) // 2])
    with (tmp_path / "demos.npy").open("wb") as fh:
        npy.write_array_header_1_0(fh, {"descr": "<f8", "fortran_order": False,
                                        "shape": (10**10, 3)})
    for name, expected in (("demos.npz", "demos.npz: not a readable .npz demonstrations "
                                         "file (BadZipFile: "),
                           ("demos.npy", "demos.npy: its header claims an array of shape "
                                         "(10000000000, 3)")):
        (tmp_path / "run.toml").write_text(f'[demos]\npath = "{name}"\n[[via_points]]\n'
                                           f'target = [1.0, 2.0]\n')
        assert main(["run", str(tmp_path / "run.toml"), "--out", str(tmp_path / "out")]) == 1
        err = capsys.readouterr().err
        assert err.startswith(f"torch-rwpo: error: {expected}") and err.count("\n") == 1, err


def test_a_real_ulimit_v_is_honoured_in_a_process_of_its_own():
    # the same under a real RLIMIT_AS, set in a child process (a limit cannot be raised
    # again once lowered): 12 GB of samples are refused before allocating, by name
    import subprocess
    import sys

    code = (
        "import resource, torch\n"
        "from torch_rwpo import ProMP\n"
        "from torch_rwpo._memory import TooLarge, _virtual_size\n"
        "resource.setrlimit(resource.RLIMIT_AS, (_virtual_size() + 2 * 10**9,"
        " resource.getrlimit(resource.RLIMIT_AS)[1]))\n"
        "try:\n"
        "    ProMP(3, 5).sample_weights(10**8)\n"
        "except TooLarge as err:\n"
        "    print(err.argument, '|', err)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("n_samples | n_samples = 100000000: "), proc.stdout
    assert "of address space left to this process (its ulimit -v, RLIMIT_AS)" in proc.stdout
