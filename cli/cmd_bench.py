"""``wrinkletk bench {reduced,fe,assembly} [--out DIR] [--json]``.

``assembly``: FE assembly throughput (energy + residual + tangent in one pass, and
residual only) per element rule (the rules of the element registry, elements with fewer
nodes first), printed as a table (or one JSON object with --json) and written to
``DIR/bench_assembly.csv`` + ``.json`` when --out is given.  ``reduced`` and
``fe`` are not implemented yet and exit with an input error.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

from wrinkletk.errors import InputError

from .common import check_out, print_json

TARGETS = ("reduced", "fe", "assembly")


def rule_names() -> tuple[str, ...]:
    """The registered element rules, elements with fewer nodes first (read when the command runs:
    importing the element registry at parser set-up would load numpy for every command)."""
    from wrinkletk.fe import elements

    return tuple(sorted(elements.rule_names(), key=lambda r: elements.rule_element(r).npe))


def register(sub) -> None:
    p = sub.add_parser("bench", help="benchmarks (assembly throughput, ...)",
                       description="Benchmarks. 'assembly': FE residual + tangent throughput per element rule.")
    p.add_argument("target", metavar="{reduced,fe,assembly}", help="what to benchmark")
    p.add_argument("--out", metavar="DIR", help="write bench_<target>.csv and .json here")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--elements", type=int, default=None, metavar="N",
                   help="assembly: about N elements per mesh (default: each element's benchmark size)")
    p.add_argument("--rules", default=None, metavar="LIST",
                   help="assembly: comma-separated element rules (default: every registered rule)")
    p.add_argument("--repeats", type=int, default=3, help="assembly: timed repetitions (minimum is kept)")
    p.set_defaults(func=run)


def run(args) -> int:
    if args.target not in TARGETS:
        raise InputError(f"bench target = {args.target!r}: must be one of {', '.join(TARGETS)}")
    if args.target != "assembly":
        raise InputError(f"bench target = {args.target!r}: not implemented yet (available: 'assembly')")
    known = rule_names()
    rules = list(known) if args.rules is None else [r.strip() for r in args.rules.split(",") if r.strip()]
    for r in rules:
        if r not in known:
            raise InputError(f"--rules entry = {r!r}: must be one of {', '.join(known)}")
    if args.elements is not None and not 8 <= args.elements <= 5_000_000:
        raise InputError(f"--elements = {args.elements}: must be between 8 and 5000000")
    if args.repeats < 1:
        raise InputError(f"--repeats = {args.repeats}: must be >= 1")
    if args.out is not None:
        check_out(args.out)
    from wrinkletk.fe.benchmark import assembly_benchmark
    from wrinkletk.fe.elements import rule_element

    rows = []
    for r in rules:
        n = args.elements or rule_element(r).bench_elements
        print(f"bench assembly: {r} (~{n} elements) ...", file=sys.stderr, flush=True)
        rows.append(assembly_benchmark(r, n, repeats=args.repeats))
    result = {"target": "assembly", "note": "wall-clock minimum; shared cores make these upper bounds",
              "results": rows}
    if args.out:
        out = Path(args.out)  # checked above, before the benchmark
        out.mkdir(parents=True, exist_ok=True)
        with open(out / "bench_assembly.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        (out / "bench_assembly.json").write_text(json.dumps(result, indent=2))
        result["files"] = [str(out / "bench_assembly.csv"), str(out / "bench_assembly.json")]
    if args.json:
        print_json(result)
    else:
        print(f"{'rule':9s} {'qp':>3s} {'elements':>9s} {'DOF':>9s} {'us/el':>8s} {'el/s':>9s} "
              f"{'DOF/s':>9s} {'res us/el':>9s} {'nnz/row':>7s} {'MiB':>7s}")
        for d in rows:
            print(f"{d['element']:9s} {d['quadrature_points']:3d} {d['elements']:9d} {d['dof']:9d} "
                  f"{d['tangent_us_per_element']:8.1f} {d['tangent_elements_per_s']:9.3g} "
                  f"{d['tangent_dof_per_s']:9.3g} {d['residual_us_per_element']:9.1f} "
                  f"{d['nnz_per_row']:7.1f} {d['matrix_MiB']:7.1f}")
        print(f"({rows[0]['threads']} Numba threads; {result['note']})")
    return 0
