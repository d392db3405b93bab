"""``mpirun -n N python -m wrinkletk_cli.mpi [SCENE.toml] --out DIR [--set k=v]... [--json] [--resume]``.

The FE model of a scene on every rank of MPI_COMM_WORLD (the distributed model
:func:`wrinkletk.fe.distributed.DistributedFEModel`: each rank assembles its slab of elements,
PETSc solves; docs/petsc.md).  ``wrinkletk fe`` calls :func:`run_mpi` when it was started by an
MPI launcher with more than one rank; this module's own entry point is the same run with
``fe.backend = 'petsc'`` set and two PETSc options (matrix type, Krylov method).  Only rank 0
checks the output folder (the checks of :func:`.common.check_out`, broadcast so that all ranks
stop together), prints and writes into DIR.  Exit codes as ``wrinkletk``: 0, 2 bad input, 1
solver failure.
"""

from __future__ import annotations

import argparse
import sys

from wrinkletk.errors import InputError, SolverError

from .common import add_scene_arguments, check_out, dumps, scene_from_args


def _check_args(args) -> str | None:
    """The one-line refusal of the command line (None: fine); run on rank 0 only."""
    from_reduced = getattr(args, "from_reduced", None)
    if from_reduced and args.resume:
        return (f"--from-reduced = {from_reduced!r} with --resume: a resumed run continues from its "
                "checkpoint; give one of the two")
    try:
        check_out(args.out, resume=args.resume, resume_file="checkpoint.npz")
    except InputError as exc:
        return str(exc)
    return None


def run_mpi(args, prog: str = "wrinkletk fe") -> int:
    """``wrinkletk fe`` on every rank (collective).  ``args``: scene, overrides, out, json, resume and
    optionally from_reduced, petsc_mat_type, krylov.  Returns the exit code (0, 2 InputError, 1
    SolverError); errors and the summary are printed by rank 0 only."""
    from pathlib import Path

    from mpi4py import MPI

    from wrinkletk.fe.distributed import DistributedFEModel

    comm = MPI.COMM_WORLD
    root = comm.Get_rank() == 0
    try:
        scene = scene_from_args(args)
        err = comm.bcast(_check_args(args) if root else None, root=0)
        if err:
            raise InputError(err)
        out = Path(args.out)
        options = {"mat_type": getattr(args, "petsc_mat_type", "aij"), "krylov": getattr(args, "krylov", "auto")}
        model = DistributedFEModel(scene, comm=comm, solver_options=options,
                                   from_reduced=getattr(args, "from_reduced", None))
        model.check_memory()
        if root:
            out.mkdir(parents=True, exist_ok=True)
        comm.Barrier()
        summary = model.run(out, resume=args.resume)
    except InputError as exc:
        if root:
            print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except SolverError as exc:
        if root:
            print(f"{prog}: solver failed: {exc}", file=sys.stderr)
        return 1
    summary["files"] = [str(out / f) for f in summary["files"]]
    if root and args.json:
        sys.stdout.write(dumps(summary) + "\n")
        sys.stdout.flush()
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m wrinkletk_cli.mpi",
                                description="FE model of a scene under MPI (PETSc GAMG); rank 0 writes DIR. "
                                            "The same as `mpirun -n N wrinkletk fe` with fe.backend = 'petsc', "
                                            "plus the PETSc matrix type and Krylov method.")
    add_scene_arguments(p)
    p.add_argument("--out", metavar="DIR", default="fe-out", help="output folder (default ./fe-out)")
    p.add_argument("--json", action="store_true", help="rank 0 prints summary.json on stdout")
    p.add_argument("--resume", action="store_true", help="continue a killed run from DIR/checkpoint.npz")
    p.add_argument("--from-reduced", metavar="DIR", help="warm start from a reduced-model result (as `wrinkletk fe`)")
    p.add_argument("--petsc-mat-type", default="aij", choices=["aij", "baij"])
    p.add_argument("--krylov", default="auto", choices=["auto", "cg", "gmres", "minres"])
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    args.overrides = ["fe.backend='petsc'"] + args.overrides
    return run_mpi(args, prog="wrinkletk_cli.mpi")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
