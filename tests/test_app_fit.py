"""``torch-rwpo fit``: the leave-one-out table, the best K and phases, fit.png; and
``[promp] phases`` in a run."""

import dataclasses

import numpy as np
import pytest
import torch

from torch_rwpo.app.cli import main
from torch_rwpo.app.config import ConfigError, load_config
from torch_rwpo.app.runner import run_config


@pytest.fixture
def sshape(tmp_path):
    """LASA's seven S shapes (every 10th step, mm) in an .npz and a config for them."""
    from optional_deps import require

    require("scipy.io", "lasa")
    from torch_rwpo.data.lasa import read_lasa

    demos = [y[::10].numpy() for y in read_lasa("Sshape", dtype=torch.float64).trajectories]
    np.savez(tmp_path / "s.npz", *demos)
    path = tmp_path / "s.toml"
    path.write_text('name = "s"\n[demos]\npath = "s.npz"\n[[via_points]]\n'
                    'target = [0.0, 0.0]\nphase = 1.0\n')
    return path


def test_fit_prints_the_table_names_the_best_and_draws_it(sshape, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["fit", str(sshape), "--out", str(out), "--ks", "4", "8", "15"]) == 0
    text = capsys.readouterr().out
    assert "s: 7 demonstrations of 2 DoFs, 100-100 steps" in text
    rows = [line.split() for line in text.splitlines() if line.startswith(("index", "aligned"))]
    assert [(r[0], r[1]) for r in rows] == [(p, k) for p in ("index", "aligned")
                                            for k in ("4", "8", "15")]
    assert [r[-1] for r in rows].count("best") == 1
    # on these demonstrations of different speeds the aligned phases win (measured: K = 8,
    # held-out error 2.1 mm against 3.4 mm)
    assert "best: K = 8 with phases 'aligned': set [promp] n_basis = 8 and phases = " \
           "'aligned'" in text
    assert (out / "fit.png").stat().st_size > 10_000


def test_phases_in_a_run_and_their_mistakes(sshape, tmp_path):
    text = sshape.read_text() + '[promp]\nn_basis = 8\nphases = "{}"\n[rwpo]\niterations = 2\n'
    fitted = {}
    for kind in ("index", "arc_length", "aligned"):
        sshape.write_text(text.format(kind))
        config = dataclasses.replace(load_config(sshape), out=tmp_path / kind)
        assert config.phases == kind
        outcome = run_config(config)
        fitted[kind] = outcome.fitted.mean
    assert not torch.equal(fitted["index"], fitted["aligned"])
    assert not torch.equal(fitted["index"], fitted["arc_length"])
    sshape.write_text(text.format("dtw"))
    with pytest.raises(ConfigError, match=r"\[promp\] phases must be one of 'index', "
                                          r"'arc_length', 'aligned', got 'dtw'"):
        load_config(sshape)


def test_fit_needs_three_demonstrations(tmp_path, capsys):
    np.savez(tmp_path / "two.npz", np.zeros((10, 2)), np.ones((10, 2)))
    (tmp_path / "two.toml").write_text('[demos]\npath = "two.npz"\n[[via_points]]\n'
                                       'target = [0.0, 0.0]\n')
    assert main(["fit", str(tmp_path / "two.toml"), "--out", str(tmp_path / "o")]) == 1
    assert "judging a fit needs at least 3 demonstrations" in capsys.readouterr().err
