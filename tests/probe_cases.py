"""Shared pieces of the elastic-moduli tests (strain probes and ``jamanalyze moduli``):
the Voigt index order, the runs they probe, K and G of a 6 × 6 tensor written out here,
a report's strain-probe figures, and the in-process command with the tests' LAMMPS."""

from __future__ import annotations

import importlib
import shlex

import numpy as np
import pytest

from jamanalysis.cli import moduli as moduli_cli
from jamanalysis.runs.params import RunParams
from jamanalysis.runs.runner import run

#: Voigt order of the stiffness tensors: xx, yy, zz, yz, xz, xy.
INDEX = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))

_main = importlib.import_module("jamanalysis.cli.main")


def make_lammps_run(lmp, tmp_path_factory, name, **kw):
    """A jammed method-I run at P = 1e-2 (case iii) on the tests' LAMMPS."""
    out = tmp_path_factory.mktemp(name) / "run"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("LAMMPS_COMMAND", shlex.join(lmp))
        summary = run(RunParams(backend="lammps", method="I", pressure=1e-2, stress="iii", **kw), out)
    assert summary["jammed"]
    return out


def make_reference_run(tmp_path_factory, name, **kw):
    """The same run on the reference engine."""
    out = tmp_path_factory.mktemp(name) / "run"
    summary = run(RunParams(backend="reference", method="I", pressure=1e-2, stress="iii", **kw), out)
    assert summary["jammed"]
    return out


def kg(C):
    """K and G of a 6 × 6 Voigt tensor: K = (1/9) Σ of its normal block, G the mean of
    ½ vᵀ C v over five orthonormal deviatoric strains (the shear components scaled by √2)."""
    C = np.asarray(C)
    dev = [np.array([1, -1, 0, 0, 0, 0]) / np.sqrt(2), np.array([1, 1, -2, 0, 0, 0]) / np.sqrt(6)]
    dev += [np.sqrt(2) * np.eye(6)[k] for k in (3, 4, 5)]
    return C[:3, :3].sum() / 9, np.mean([0.5 * v @ C @ v for v in dev])


def probe_figures(rep):
    """The strain-probe moduli and tensors of a ``probe_moduli`` report."""
    return {"K": rep["bulk_modulus"]["strain_probe"], "G": rep["shear_modulus"]["strain_probe"],
            "K_affine": rep["affine"]["bulk_modulus"]["strain_probe"],
            "G_affine": rep["affine"]["shear_modulus"]["strain_probe"],
            "C": np.asarray(rep["stiffness_tensor"]["strain_probe"]),
            "C_affine": np.asarray(rep["affine"]["stiffness_tensor"]["strain_probe"])}


@pytest.fixture
def jam(monkeypatch, lmp, capsys):
    """``jamanalyze ARGS...`` in-process with the tests' LAMMPS: (exit code, stdout, stderr)."""
    registered = _main._register_optional

    def register(sub):
        registered(sub)
        if "moduli" not in sub.choices:
            moduli_cli.register(sub)

    monkeypatch.setattr(_main, "_register_optional", register)
    monkeypatch.setenv("LAMMPS_COMMAND", shlex.join(lmp))

    def go(*args):
        code = _main.main([str(a) for a in args])
        out, err = capsys.readouterr()
        return code, out, err
    return go
