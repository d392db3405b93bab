"""The same FE model tests on both linear-solver backends (issue 7: ``fe.backend``).

Backends: ``pyamg`` (the scipy / pyamg solvers, the default), ``petsc`` (PETSc CG + GAMG in
one process) and ``petsc-2ranks`` (``mpirun -n 2 wrinkletk fe``: the distributed model of
:mod:`wrinkletk.fe.distributed`).  Checked on each: the homogeneous confined state to 1e-10
(Newton from u = 0 with the backend's iterative solver), an onset run (flat below, stripes of
the theory wavelength above eps_c), checkpoint + resume, and the snapshot fields; the PETSc
answers equal the pyamg ones to the solver tolerance, and the 2-rank checkpoint has the
content of the 1-rank one (it resumes in one process).

The PETSc cases skip, with the reason, when petsc4py/mpi4py do not import (the default venv;
install: docs/petsc.md) or mpirun is missing; the checks of the key itself run everywhere.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from fault_injection import StopAfter
from wrinkletk.errors import InputError
from wrinkletk.fe.petsc_solver import petsc_available
from wrinkletk.scene import Scene

OK, WHY = petsc_available()
WHY = f"{WHY}; install: docs/petsc.md"
MPIRUN = shutil.which("mpirun")
FAULTS = Path(__file__).resolve().parent / "fault_injection.py"
MPI_ENV = {"OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1", "NUMBA_NUM_THREADS": "1",
           "OMP_NUM_THREADS": "1", "OMPI_MCA_rmaps_base_oversubscribe": "1", "OMPI_MCA_mpi_yield_when_idle": "1"}
needs_petsc = pytest.mark.skipif(not OK, reason=WHY)
needs_mpirun = pytest.mark.skipif(not OK or MPIRUN is None,
                                  reason=WHY if not OK else "mpirun not found (Debian: openmpi-bin)")
BACKENDS = [pytest.param("pyamg", id="pyamg"),
            pytest.param("petsc", id="petsc", marks=needs_petsc),
            pytest.param("petsc-2ranks", id="petsc-2ranks", marks=needs_mpirun)]

# small roller box (tests/test_fe_cli.py), Hex8, 4 elements per wavelength, two snapshots below the onset
SCENE = ["geometry.Lx=12.0", "geometry.Ly=6.0", "geometry.depth=4.0", "fe.elements_per_wavelength=4",
         "fe.element='hex8'", "loading.eps_p=[0.03, 0.05]", "output.plots=false", "output.von_mises=true"]


def overrides(backend: str, extra=()) -> list[str]:
    """Scene overrides of a backend: pyamg with its iterative solver (amg), or PETSc."""
    b = ["fe.solver='amg'"] if backend == "pyamg" else ["fe.backend='petsc'"]
    return list(SCENE) + list(extra) + b


def mpirun(n: int, args: list[str], cwd=None, env=None, timeout: float = 1800):
    e = dict(os.environ, **MPI_ENV, **(env or {}))
    return subprocess.run([MPIRUN, "-n", str(n), sys.executable, *args], capture_output=True, text=True,
                          timeout=timeout, env=e, cwd=cwd)


def run_fe(backend: str, out: Path, extra=(), resume: bool = False, stop_after: int | None = None):
    """One ``wrinkletk fe`` run of SCENE + extra on a backend; returns (exit code, summary or None, stderr).
    ``stop_after``: the run is cut by a fault the test injects after that many increments
    (:class:`fault_injection.StopAfter` around the model's progress)."""
    ov = overrides(backend, extra)
    if backend == "petsc-2ranks":
        cli = ["-m", "wrinkletk_cli.main"] if not stop_after else [str(FAULTS), "stop-after", str(stop_after)]
        args = cli + ["fe", "--out", str(out), "--json"] + (["--resume"] if resume else [])
        for kv in ov:
            args += ["--set", kv]
        r = mpirun(2, args, cwd=out.parent)
        return r.returncode, (json.loads(r.stdout) if r.returncode == 0 else None), r.stderr
    from wrinkletk.errors import SolverError
    from wrinkletk.fe.model import FEModel

    out.mkdir(exist_ok=True)
    quiet = (lambda m: None)
    try:
        s = FEModel(Scene.default().with_overrides(ov),
                    progress=StopAfter(stop_after, quiet) if stop_after else quiet).run(out, resume=resume)
    except SolverError as exc:
        return 1, None, str(exc)
    s["files"] = [str(out / f) for f in s["files"]]
    return 0, s, ""


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Uninterrupted SCENE runs, one per backend, made on first use."""
    cache = {}

    def get(backend):
        if backend not in cache:
            out = tmp_path_factory.mktemp(backend) / "run"
            code, s, err = run_fe(backend, out)
            assert code == 0, err[-3000:]
            cache[backend] = (s, out)
        return cache[backend]

    return get


def without_backend(scene: dict) -> dict:
    sc = json.loads(json.dumps(scene))
    for k in ("backend", "solver"):
        sc["fe"].pop(k, None)
    return sc


def assert_same_run(s, out, s_ref, out_ref, rtol_u=1e-7):
    """Same snapshots (pattern, energy, amplitudes, field npz) and final displacement to solver tolerance."""
    assert s["increments"] == s_ref["increments"]
    assert len(s["snapshots"]) == len(s_ref["snapshots"])
    for a, b in zip(s["snapshots"], s_ref["snapshots"]):
        assert a["pattern"] == b["pattern"] and a["eps_p"] == b["eps_p"]
        assert abs(a["energy"] - b["energy"]) <= 1e-9 * abs(b["energy"])
        assert abs(a["amplitude_ptp"] - b["amplitude_ptp"]) <= 1e-6 * b["amplitude_ptp"]
    with np.load(out / "checkpoint.npz") as z, np.load(out_ref / "checkpoint.npz") as zr:
        assert z["u"].shape == zr["u"].shape
        assert np.abs(z["u"] - zr["u"]).max() <= rtol_u * np.abs(zr["u"]).max()


# ---------------------------------------------------------------------------- the key itself (no PETSc needed)
def test_backend_key_validation():
    assert Scene.default().fe.backend == "pyamg"
    with pytest.raises(InputError, match="fe.backend = \"mumps\": must be one of 'pyamg', 'petsc'"):
        Scene.default().with_overrides(["fe.backend='mumps'"])


def test_missing_petsc_is_an_input_error_naming_key_value_allowed_and_install(monkeypatch):
    from wrinkletk.fe import petsc_solver
    from wrinkletk.fe.model import FEModel

    monkeypatch.setattr(petsc_solver, "petsc_available",
                        lambda: (False, "petsc4py/mpi4py not importable (ModuleNotFoundError: No module named "
                                        "'petsc4py')"))
    with pytest.raises(InputError) as exc:
        FEModel(Scene.default().with_overrides(SCENE + ["fe.backend='petsc'"]), progress=lambda m: None)
    msg = str(exc.value)
    for part in ("fe.backend = 'petsc'", "No module named 'petsc4py'", "'pyamg'", "apt-get install",
                 "python3-petsc4py-real", "docs/petsc.md"):
        assert part in msg


@pytest.mark.parametrize("extra,match", [("fe.solver='pmg'", "fe.solver = 'pmg' with fe.backend = 'petsc'"),
                                         ("fe.solver='direct'", "allowed: fe.solver = 'auto' or 'amg'"),
                                         ("fe.inertia=true", "fe.inertia = true with fe.backend = 'petsc'")])
def test_petsc_backend_refuses_solvers_it_does_not_have(extra, match):
    from wrinkletk.fe.model import FEModel

    sc = Scene.default().with_overrides(SCENE + ["fe.element='hex20'", "fe.backend='petsc'", extra])
    with pytest.raises(InputError, match=match):
        FEModel(sc, progress=lambda m: None)


@pytest.mark.skipif(OK, reason="checks the message of a machine without petsc4py")
def test_cli_without_petsc_exits_2_with_one_line(tmp_path):
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "wrinkletk_cli.main", "fe", "--out", str(out), "--set",
                        "fe.backend='petsc'"], capture_output=True, text=True)
    assert r.returncode == 2 and "fe.backend = 'petsc'" in r.stderr and "docs/petsc.md" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not out.exists()


def test_mpi_world_size_from_the_launcher_environment():
    from wrinkletk.fe.distributed import mpi_world_rank, mpi_world_size

    assert mpi_world_size({}) == 1 and mpi_world_rank({}) == 0
    assert mpi_world_size({"OMPI_COMM_WORLD_SIZE": "4", "OMPI_COMM_WORLD_RANK": "3"}) == 4
    assert mpi_world_rank({"OMPI_COMM_WORLD_SIZE": "4", "OMPI_COMM_WORLD_RANK": "3"}) == 3
    assert mpi_world_size({"PMI_SIZE": "8", "PMI_RANK": "1"}) == 8 and mpi_world_rank({"PMI_RANK": "1"}) == 1
    assert mpi_world_rank({"PMIX_RANK": "2"}) == 2
    with pytest.raises(InputError, match="OMPI_COMM_WORLD_SIZE = 'x'"):
        mpi_world_size({"OMPI_COMM_WORLD_SIZE": "x"})


@needs_mpirun
def test_mpirun_with_the_pyamg_backend_is_refused(tmp_path):
    r = mpirun(2, ["-m", "wrinkletk_cli.main", "fe", "--out", str(tmp_path / "run")] +
               sum((["--set", kv] for kv in SCENE), []))
    assert r.returncode == 2
    assert r.stderr.count("fe.backend = 'pyamg' under MPI (2 ranks)") == 1  # one line, from rank 0 only
    assert not (tmp_path / "run").exists()


# ---------------------------------------------------------------------------- homogeneous state
HOMOGENEOUS = textwrap.dedent('''
    import json, sys
    import numpy as np
    from wrinkletk import theory
    from wrinkletk.fe import assembly as fa, bcs, elements as el, mesh as fm
    from wrinkletk.fe.linsolve import make_solver
    from wrinkletk.fe.newton import newton
    from wrinkletk.fe.states import homogeneous_displacement
    backend, boundary, name = sys.argv[1:4]
    rule = el.element_rule(name)
    m = fm.box_mesh(4.0, 3.0, 3.0, 4, 3, element=rule.mesh_element, film_layers=3, grading=1.3,
                    periodic=(0, 1) if boundary == "periodic" else ())
    nm = bcs.periodic_node_map(m) if boundary == "periodic" else None
    fixed = bcs.periodic_dofs(m, nm) if boundary == "periodic" else bcs.roller_dofs(m)
    X = m.X if nm is None else m.X[np.unique(nm, return_index=True)[1]]
    if backend == "petsc-2ranks":
        from wrinkletk.fe.distributed import DistributedAssembler
        asm = DistributedAssembler(m, rule, nm, fixed)
        solver = make_solver("petsc", rtol=1e-10)
    else:
        asm = fa.Assembler(m, rule, node_map=nm)
        solver = make_solver("amg" if backend == "pyamg" else "petsc", X=X, rtol=1e-10)
    asm.set_layers(mu_f=10.0, eps_p=0.05, energy_per="expanded")
    res = newton(asm, np.zeros((asm.n_nodes, 3)), fixed, solver, rtol=1e-13, atol=1e-13, max_iter=15)
    u = bcs.expand_field(nm, res.u)
    uh = homogeneous_displacement(m, theory.homogeneous_state(0.05, 10.0, energy_per="expanded").l)
    out = {"converged": bool(res.converged), "err": float(np.abs(u - uh).max()), "scale": float(np.abs(uh).max()),
           "krylov": int(res.krylov_iterations), "newton": int(res.iterations)}
    if backend != "petsc-2ranks" or asm.rank == 0:
        print(json.dumps(out))
''')


@pytest.mark.parametrize("boundary", ["rollers", "periodic"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_homogeneous_confined_state_from_zero(backend, boundary, tmp_path):
    """Newton from u = 0 with the backend's iterative solver (pyamg SA-CG, PETSc GAMG-CG in 1 and 2
    processes) reaches the exact homogeneous confined state (Hex20, mu_ratio 10, eps_p 0.05) to 1e-10."""
    script = tmp_path / "hom.py"
    script.write_text(HOMOGENEOUS)
    if backend == "petsc-2ranks":
        r = mpirun(2, [str(script), backend, boundary, "hex20"])
    else:
        r = subprocess.run([sys.executable, str(script), backend, boundary, "hex20"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-3000:]
    res = json.loads(r.stdout.strip().splitlines()[-1])
    assert res["converged"] and res["newton"] >= 2 and res["krylov"] > 0  # the iterative solver did the work
    assert res["err"] < 1e-10 * max(1.0, res["scale"])


# ---------------------------------------------------------------------------- snapshots and checkpoints
@pytest.mark.parametrize("backend", BACKENDS)
def test_snapshot_fields_equal_the_pyamg_run(backend, runs):
    """Snapshot entries and the field npz (x, y, w, von Mises, metadata) of the backend's run equal
    the pyamg run's to solver tolerance; only the output files of the contract are in the folder
    (under MPI: rank 0 wrote, once)."""
    from wrinkletk.analysis import load_field

    s, out = runs(backend)
    s_ref, out_ref = runs("pyamg")
    assert s["mesh"]["solver"] == ("amg" if backend == "pyamg" else "petsc")
    assert s.get("mpi_ranks", 1) == (2 if backend == "petsc-2ranks" else 1)
    assert sorted(p.name for p in out.iterdir()) == sorted([Path(f).name for f in s["files"]] + ["checkpoint.npz"])
    assert_same_run(s, out, s_ref, out_ref)
    for a, b in zip(s["snapshots"], s_ref["snapshots"]):
        f, fr = load_field(out / a["field"]), load_field(out_ref / b["field"])
        assert np.array_equal(f.x, fr.x) and np.array_equal(f.y, fr.y) and f.periodic == fr.periodic
        assert np.abs(f.w - fr.w).max() <= 1e-7 * np.abs(fr.w).max()
        assert np.abs(f.von_mises - fr.von_mises).max() <= 1e-7 * np.abs(fr.von_mises).max()
        with np.load(out / a["field"]) as z, np.load(out_ref / b["field"]) as zr:
            assert sorted(z.files) == sorted(zr.files)
    assert without_backend(s["scene"]) == without_backend(s_ref["scene"])


@pytest.mark.parametrize("backend", BACKENDS)
def test_checkpoint_and_resume(backend, runs, tmp_path):
    """Stop after 2 increments, resume: the run ends as the uninterrupted one of the same backend
    (to 1e-10) and as the pyamg run (to solver tolerance); the checkpoint has the same content
    (keys, field shape, history rows) on every backend."""
    s_full, out_full = runs(backend)
    s_ref, out_ref = runs("pyamg")
    cut = tmp_path / "cut"
    code, _, err = run_fe(backend, cut, stop_after=2)
    assert code == 1 and "stopped after 2" in err
    assert (cut / "checkpoint.npz").is_file() and not (cut / "summary.json").exists()
    with np.load(cut / "checkpoint.npz") as z, np.load(out_ref / "checkpoint.npz") as zr:
        assert sorted(z.files) == sorted(zr.files)
        meta, meta_ref = json.loads(str(z["meta"])), json.loads(str(zr["meta"]))
        assert sorted(meta) == sorted(meta_ref) and z["u"].shape == zr["u"].shape
        assert [h["kind"] for h in meta["history"]] == [h["kind"] for h in meta_ref["history"][:len(meta["history"])]]
    code, s, err = run_fe(backend, cut, resume=True)
    assert code == 0, err[-3000:]
    assert_same_run(s, cut, s_full, out_full, rtol_u=1e-10)
    assert_same_run(s, cut, s_ref, out_ref)


@pytest.mark.slow  # two mpirun runs and a resume: ~40 s on the loaded 2-core box
@needs_mpirun
def test_two_rank_checkpoint_resumes_in_one_process(runs, tmp_path):
    """A checkpoint written by ``mpirun -n 2`` is the single-process one: ``wrinkletk fe --resume``
    in one process (PETSc backend) finishes it with the result of the uninterrupted 2-rank run."""
    s2, out2 = runs("petsc-2ranks")
    cut = tmp_path / "cut"
    code, _, err = run_fe("petsc-2ranks", cut, stop_after=3)
    assert code == 1 and "stopped after 3" in err
    code, s, err = run_fe("petsc", cut, resume=True)
    assert code == 0, err
    assert_same_run(s, cut, s2, out2)


# ---------------------------------------------------------------------------- onset
def onset_overrides():
    from wrinkletk import theory

    on = theory.onset_for_scene(Scene.default().with_overrides(SCENE + ["geometry.depth=inf"]))
    L = on.wavelength
    return on, ["geometry.depth=inf", f"geometry.Lx={2 * L!r}", f"geometry.Ly={L / 2!r}", "fe.boundary='periodic'",
                "fe.elements_per_wavelength=8", "fe.depth_wavelengths=1.0",
                f"loading.eps_p=[{0.9 * on.eps_c!r}, {1.15 * on.eps_c!r}]"]


@pytest.mark.slow  # past the onset GAMG-CG needs hundreds of iterations per solve: ~1-2 min per PETSc backend
@pytest.mark.parametrize("backend", BACKENDS)
def test_onset_below_flat_above_stripes(backend, tmp_path):
    """Periodic strip of two theory wavelengths (Hex8, mu_ratio 10, 1 % noise): at 0.9 eps_c the
    surface stays at the noise level, at 1.15 eps_c stripes of the theory wavelength (3 %) form;
    every backend gives the pyamg answer to solver tolerance."""
    on, extra = onset_overrides()
    code, s, err = run_fe(backend, tmp_path / "run", extra=extra)
    assert code == 0, err[-3000:]
    below, above = s["snapshots"]
    assert below["amplitude_ptp"] < 0.05 and above["amplitude_ptp"] > 0.2
    assert above["pattern"] == "stripes" and abs(above["wavelength"] / on.wavelength - 1.0) < 0.03
    if backend != "pyamg":
        code, s_ref, err = run_fe("pyamg", tmp_path / "ref", extra=extra)
        assert code == 0, err
        assert_same_run(s, tmp_path / "run", s_ref, tmp_path / "ref", rtol_u=1e-6)
