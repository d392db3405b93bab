"""``wrinkletk fe [SCENE.toml] [--out DIR] [--set key=value]... [--json] [--resume] [--from-reduced DIR]``.

Runs the 3D finite-element model of a scene (:class:`wrinkletk.fe.model.FEModel`): prints a
memory estimate first and refuses a scene that would not fit (exit 2), then writes into
DIR the snapshot fields (npz, docs/architecture.md 'File contracts'), VTU/PNG if the scene asks for them,
history.csv, a checkpoint after every converged increment and summary.json.  Progress on
stderr; ``--json`` prints the summary as one JSON object on stdout.  A non-empty DIR is
refused unless ``--resume`` (continue from DIR/checkpoint.npz with the same scene).
``--from-reduced RDIR`` warm-starts from the reduced result in RDIR (:mod:`wrinkletk.fe.warmstart`:
same mu_ratio, K_over_mu, energy_per, Lx, Ly; the snapshot at or below the first loading.eps_p).
``--from-twin`` first runs the reduced model's twin of the scene (:mod:`wrinkletk.twin`: the same
box and imperfection; a roller box's mirror-doubled box) to the first loading.eps_p into DIR/reduced
and warm-starts from it (monotonic loading).

Under MPI (``mpirun -n N wrinkletk fe ...`` with ``fe.backend = "petsc"``; detected from the
launcher's environment, OMPI_COMM_WORLD_SIZE or PMI_SIZE > 1, mpi4py is imported only then)
the run is the distributed model (:func:`wrinkletk_cli.mpi.run_mpi`): each rank assembles
its slab of elements, PETSc solves; same outputs, only rank 0 writes and prints.
"""

from __future__ import annotations

from wrinkletk.errors import InputError

from .common import add_scene_arguments, check_out, print_json, print_summary, scene_from_args, warn_box


def register(sub) -> None:
    p = sub.add_parser("fe", help="3D finite-element model (Hex20 neo-Hookean bilayer)",
                       description="Full 3D FE model of the scene: stabilised incremental expansion, "
                                   "snapshots, analysis. Under `mpirun -n N` (with --set fe.backend=\"'petsc'\") "
                                   "the elements are split over the ranks; same outputs, rank 0 writes "
                                   "(docs/petsc.md).")
    add_scene_arguments(p)
    p.add_argument("--out", metavar="DIR", default="fe-out", help="output folder (default ./fe-out)")
    p.add_argument("--json", action="store_true", help="print summary.json on stdout")
    p.add_argument("--resume", action="store_true", help="continue a killed run from DIR/checkpoint.npz")
    p.add_argument("--from-reduced", metavar="DIR",
                   help="warm start from a reduced-model result of the same scene (the --out folder of "
                        "`wrinkletk screen`): its snapshot at or below the first loading.eps_p is mapped onto "
                        "the mesh and the FE march starts at that load")
    p.add_argument("--from-twin", action="store_true",
                   help="warm start from the reduced model's twin of this scene (same box and imperfection; on a "
                        "roller box its mirror-doubled box), run first to the first loading.eps_p into DIR/reduced")
    p.set_defaults(func=run)


def run(args) -> int:
    from wrinkletk.fe.distributed import mpi_world_size

    if mpi_world_size() > 1:
        from .mpi import run_mpi

        return run_mpi(args)  # collective; prints its own errors on rank 0 only
    scene = scene_from_args(args)
    if args.from_reduced and args.resume:
        raise InputError(f"--from-reduced = {args.from_reduced!r} with --resume: a resumed run continues from its "
                         "checkpoint; give one of the two")
    if args.from_twin and (args.resume or args.from_reduced):
        other = "--resume" if args.resume else f"--from-reduced = {args.from_reduced!r}"
        raise InputError(f"--from-twin with {other}: give one of the two")
    if args.from_twin and scene.loading.protocol != "monotonic":
        raise InputError(f"--from-twin: loading.protocol = {scene.loading.protocol!r}; allowed: 'monotonic'")
    out = check_out(args.out, resume=args.resume, resume_file="checkpoint.npz")
    from wrinkletk.fe.model import FEModel

    model = FEModel(scene, from_reduced=args.from_reduced)  # checks the warm-start source first
    if not args.resume:  # a resumed run is refused by the checkpoint if its scene differs
        warn_box(scene, "wrinkletk fe")
    model.check_memory()  # before creating anything
    out.mkdir(parents=True, exist_ok=True)
    if args.from_twin:
        from wrinkletk.twin import run_twin

        model = FEModel(scene, from_reduced=run_twin(scene, out / "reduced", model.progress))
    summary = model.run(out, resume=args.resume)
    summary["files"] = [str(out / f) for f in summary["files"]]
    if args.json:
        print_json(summary)
    else:
        print_summary(summary, out)
    return 0
