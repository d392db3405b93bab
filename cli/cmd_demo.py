"""``wrinkletk demo``: the main job on a built-in scene -- hexagonal wrinkles at mu_f/mu_s = 10.

Scene (no file needed): mu_f/mu_s = 10, K/mu = 20, energy per expanded volume (the project default),
half-space substrate, a 140 h x 140 h periodic film (about 12.5 wavelengths), eps_p = 0.08 (the
paper's Fig. 5 value, 4 % above the exact onset 0.0766), 1 % h Gaussian noise, seed 0, reduced
model at 12 points per wavelength.  Finishes in well under a minute on 2 cores.  Prints a short
summary and the PNG path; --json prints the summary JSON instead.
"""

from __future__ import annotations

from pathlib import Path

from wrinkletk.scene import Scene

from .cmd_screen import Progress, run_scene
from .common import number_text, print_json, steps_text

DEMO_OVERRIDES = [
    "material.mu_ratio=10", "geometry.Lx=140", "geometry.Ly=140", "loading.eps_p=[0.08]",
    "reduced.points_per_wavelength=12", "imperfection.amplitude=0.01", "imperfection.seed=0",
]


def demo_scene() -> Scene:
    return Scene.default().with_overrides(DEMO_OVERRIDES)


def register(sub) -> None:
    p = sub.add_parser("demo", help="hexagonal wrinkles at mu_f/mu_s = 10 on a built-in scene (< 1 min)",
                       description="Main job on a built-in scene: the reduced model grows hexagonal "
                       "dents from noise at mu_f/mu_s = 10 just above onset (paper Fig. 3c/5).")
    p.add_argument("--out", default="wrinkletk-demo", metavar="DIR", help="output folder (default wrinkletk-demo)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a key of the demo scene (repeatable)")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run)


def run(args) -> int:
    scene = demo_scene().with_overrides(args.overrides)
    result, summary = run_scene(scene, args.out, Progress(not args.quiet))
    if args.json:
        print_json(summary)
        return 0
    s = summary["snapshots"][-1]
    pngs = [f for f in summary["files"] if f.endswith(".png")]
    onset = summary["onset"]
    print(f"wrinkletk demo: mu_f/mu_s = {scene.material.mu_ratio:g}, eps_p = {s['eps_p']:g} "
          f"({s['eps_p'] / onset['eps_c']:.3f} x exact onset {onset['eps_c']:.4g}), "
          f"{scene.geometry.Lx:g} x {scene.geometry.Ly:g} h")
    print(f"  pattern {s['pattern'] or s.get('pattern_note') or 'n/a'}, wavelength {number_text(s['wavelength'], '.3g')} h "
          f"(theory {onset['wavelength']:.3g} h), rms {s['amplitude_rms']:.3g} h, "
          f"min/max w {number_text(s.get('w_min'), '.3g')}/{number_text(s.get('w_max'), '.3g')} h")
    print(f"  {steps_text(s)}; runtime {summary['runtime_s']:.1f} s (relaxation {summary['relax_s']:.1f} s, "
          "the rest set-up, analysis and files)")
    if pngs:
        print(f"  PNG: {Path(pngs[-1]).resolve()}")
    return 0
