"""``wrinkletk analyze FIELD.npz [--json] [--plot PNG]``: pattern analysis of one field file.

Reads a field npz (docs/architecture.md, 'File contracts'), analyses the height (or
``--field von_mises``, the paper's stress maxima with ``--polarity bumps``) and prints a short summary, or with
``--json`` exactly one JSON object with the keys ``pattern``, ``wavelength``, ``counts``,
``defects``, ``psi6``, ``n_cells``, ``polarity``, ``spectrum`` (plus details).
"""

from __future__ import annotations

import sys
from pathlib import Path

from wrinkletk.analysis import analyze_file
from wrinkletk.analysis.core import POLARITIES
from wrinkletk.analysis.field import FIELD_NAMES
from wrinkletk.errors import InputError

from .common import print_json


PLOT_SUFFIXES = (".png", ".pdf", ".svg")


def register(sub) -> None:
    p = sub.add_parser("analyze", help="analyse a field file: wavelength, Voronoi defects, psi6, pattern",
                       description="Pattern analysis of a top-surface field (npz with x, y, w, periodic, "
                       "eps_p[, von_mises, meta]): dominant wavelength, lattice sites at local extrema, "
                       "Voronoi coordination counts and defects, psi6, pattern class.")
    p.add_argument("field_file", metavar="FIELD.npz", help="field file (docs/architecture.md, File contracts)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--plot", metavar="PNG", help="write the defect map and counts histogram to PNG")
    p.add_argument("--field", default="height", help=f"field to analyse: {', '.join(FIELD_NAMES)} "
                   "(default: height)")
    p.add_argument("--polarity", default="auto", help=f"lattice sites: {', '.join(POLARITIES)} "
                   "(dimples = minima, bumps = maxima; default: auto, from the skewness)")
    p.add_argument("--sites", action="store_true",
                   help="with --json: also list every site and every defect cluster")
    p.set_defaults(func=run)


def run(args) -> int:
    if args.field not in FIELD_NAMES:
        raise InputError(f"--field: {args.field!r} is not allowed; allowed: {', '.join(FIELD_NAMES)}")
    if args.polarity not in POLARITIES:
        raise InputError(f"--polarity: {args.polarity!r} is not allowed; allowed: {', '.join(POLARITIES)}")
    if args.plot:
        if Path(args.plot).suffix.lower() not in PLOT_SUFFIXES:
            raise InputError(f"--plot {args.plot!r}: the file name must end in one of {', '.join(PLOT_SUFFIXES)}")
        if Path(args.plot).resolve() == Path(args.field_file).resolve():
            raise InputError(f"--plot {args.plot!r}: is the input field file; choose another name")
        parent = Path(args.plot).resolve().parent
        if not parent.is_dir():
            raise InputError(f"--plot: folder {str(parent)!r} does not exist; give a PNG path in an existing folder")
    a = analyze_file(args.field_file, field=args.field, polarity=args.polarity)
    if args.plot:
        from wrinkletk.analysis.plot import plot_analysis

        plot_analysis(a, args.plot)
    if args.json:
        print_json(a.to_dict(sites=args.sites))
        return 0
    c = a.counts
    print(f"{args.field_file}: {a.pattern} ({a.reason})")
    if a.pattern != "flat":
        print(f"  wavelength {a.wavelength:.4g} h; polarity {a.polarity}; field {a.field}; "
              f"{'periodic' if a.periodic else 'bounded (border cells excluded)'}")
        print(f"  {a.n_cells} cells of {a.n_sites} sites: 4:{c['4']} 5:{c['5']} 6:{c['6']} 7:{c['7']} "
              f"8:{c['8']}; defects {a.defects}; 5-7 dislocations {a.dislocations}; "
              f"sum(6-n) {a.euler_sum}")
        print(f"  psi6 global {a.psi6:.3f}, local {a.psi6_local:.3f}; psi4 {a.psi4:.3f}")
    if args.plot:
        print(f"  plot: {args.plot}")
    sys.stdout.flush()
    return 0
