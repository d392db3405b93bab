"""``wrinkletk theory``: exact onset of wrinkling and the classical thin-film estimates."""

from __future__ import annotations

import math

from wrinkletk import theory
from wrinkletk.errors import InputError

from .common import print_json


# option name of each scene key checked by theory.onset, for error messages
_OPTION = {"material.mu_ratio": "--mu-ratio", "material.K_over_mu": "--K-over-mu", "geometry.depth": "--depth"}


def _float(option: str, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise InputError(f"{option} {text!r}: not a number") from None


def register(sub) -> None:
    p = sub.add_parser(
        "theory", help="exact onset strain and wavelength of wrinkling (and classical estimates)",
        description="Exact finite-strain onset of wrinkling of the compressible neo-Hookean bilayer "
        "under confined film expansion (docs/physics.md, Exact onset theory), with the classical thin-film estimates.",
    )
    p.add_argument("--mu-ratio", required=True, type=str, metavar="R", help="film/substrate shear modulus ratio (> 1)")
    p.add_argument("--K-over-mu", default="20", type=str, metavar="K", help="bulk/shear ratio of both layers (default 20)")
    p.add_argument("--depth", default="inf", type=str, metavar="H",
                   help="substrate depth in units of h with a roller bottom (default inf: half-space)")
    p.add_argument("--energy-per", default="expanded", choices=["expanded", "reference"],
                   help="film energy per unit expanded volume (ABAQUS Expansion, reproduces the paper; "
                   "default) or per unit reference volume (paper Eq. 1 as written)")
    p.add_argument("--cubic", action="store_true",
                   help="also compute the cubic (hexagon) coefficient C3 of the triad energy at onset "
                   "(a few seconds; C3 > 0: hexagonal dents favoured)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args) -> int:
    mu_ratio = _float("--mu-ratio", args.mu_ratio)
    K_over_mu = _float("--K-over-mu", args.K_over_mu)
    depth = _float("--depth", args.depth)
    try:
        o = theory.onset(mu_ratio, K_over_mu, depth, args.energy_per)
    except InputError as exc:
        msg = str(exc)
        for key, opt in _OPTION.items():
            msg = msg.replace(key + " =", opt).replace(key, opt)
        raise InputError(msg) from None
    d = o.to_dict()
    keys = ["mu_ratio", "K_over_mu", "depth", "energy_per", "eps_c", "wavelength", "k_c", "eps_c_fvk",
            "wavelength_fvk", "l_c", "P11_c"]
    if args.cubic:
        from wrinkletk.theory_cubic import cubic_coefficient

        d["C3"] = cubic_coefficient(mu_ratio, K_over_mu, depth, args.energy_per)
        keys.append("C3")
    if args.json:
        print_json({k: d[k] for k in keys})
        return 0
    depth_txt = "inf (half-space)" if math.isinf(o.depth) else f"{o.depth:g} h (roller bottom)"
    print(f"mu_f/mu_s = {o.mu_ratio:g}, K/mu = {o.K_over_mu:g}, depth = {depth_txt}, energy per {o.energy_per} volume")
    print(f"  exact onset      eps_c = {o.eps_c:.6g}   wavelength = {o.wavelength:.6g} h   (k_c = {o.k_c:.6g}/h)")
    print(f"  thin-film (FvK)  eps_c = {o.eps_c_fvk:.6g}   wavelength = {o.wavelength_fvk:.6g} h   "
          f"(exact/FvK: {o.eps_c / o.eps_c_fvk:.4f}, {o.wavelength / o.wavelength_fvk:.4f})")
    print(f"  film at onset    thickness stretch l = {o.l_c:.6g}, in-plane stress P11 = {o.P11_c:.6g} mu_s")
    if args.cubic:
        kind = "hexagonal dents" if d["C3"] > 0 else "hexagonal bumps"
        print(f"  triad energy     C3 = {d['C3']:.5g}  (Pi_3 = C3 mu_s k_c^2 A1 A2 A3: {kind} favoured)")
    return 0
