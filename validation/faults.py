"""Faults and bad input (issue 6 item 6): every case through the real command line.

Each case runs ``python -m wrinkletk_cli.main ...`` as a subprocess in a scratch folder and asserts:
  * the exit code is the DESIGN.md one (2 bad input, 1 failure; 0 where the run must succeed);
  * stderr has exactly one error line ``wrinkletk CMD: error: ...`` / ``... solver failed: ...`` and
    no Python traceback;
  * nothing on disk is lost or half-written: files that existed before are byte-identical, no
    temporary file is left behind, every new file is complete (npz loads, JSON parses, PNG decodes).
Cases: invalid scenes (unknown key, wrong type, out of range, malformed TOML), corrupt / truncated /
wrong-shaped / NaN npz for ``analyze``, an --out that exists (screen, fe, sweep, analyze --plot), an FE
run stopped mid-way then resumed (same result as an uninterrupted run), a corrupt checkpoint, a full
disk (a file-size rlimit, EFBIG, and injected ENOSPC after N bytes, mid-write).

Known failures (bugs in library/CLI code this check does not own) are listed in KNOWN with the bug;
they are reported as such in the table and do not fail the exit code unless --strict; a known
failure that starts passing is reported as "fixed" (remove it from KNOWN).

    .venv/bin/python validation/faults.py --out validation/report/faults [--full] [--only NAME,...]
"""

from __future__ import annotations

import argparse
import csv
import errno
import hashlib
import json
import os
import re
import resource
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

PY = sys.executable
ERR_RE = re.compile(r"^wrinkletk [\w-]+: (error|solver failed): ")
TMP_RE = re.compile(r"(^\..*\.tmp)|(\.tmp\d*$)|(^\..*\.(png|npz|json)$)")

# a small reduced scene (about 2 s) and the FE strip of tests/test_fe_cli.py (about 30 s)
SCREEN = ["--set", "geometry.Lx=40.0", "--set", "geometry.Ly=40.0", "--set", "reduced.points_per_wavelength=8",
          "--set", "loading.eps_p=[0.08]", "--quiet"]
FE = ["--set", "geometry.Lx=12.0", "--set", "geometry.Ly=3.0", "--set", "geometry.depth=6.0",
      "--set", "fe.elements_per_wavelength=4", "--set", "loading.eps_p=[0.03, 0.05]", "--set", "output.plots=false"]

# case name -> the bug (kept honest: these are failures, shown as such in the table)
KNOWN = {
}


@dataclass
class Outcome:
    name: str
    group: str
    command: str
    expect: tuple
    rc: int | None = None
    message: str = ""
    clean: bool = False
    files_ok: bool = False
    files_note: str = ""
    extra_ok: bool = True
    extra_note: str = ""
    seconds: float = 0.0
    stderr: str = field(default="", repr=False)

    @property
    def passed(self) -> bool:
        return self.clean and self.files_ok and self.extra_ok


# ----------------------------------------------------------------------------------------------- helpers
def cli(args, cwd, env=None, preexec=None, wrapper: str | None = None, timeout=900):
    """Run the CLI; ``wrapper`` is Python code run first in the child (fault injection)."""
    e = dict(os.environ, MPLBACKEND="Agg", **(env or {}))
    if wrapper is None:
        cmd = [PY, "-m", "wrinkletk_cli.main", *args]
    else:
        code = wrapper + "\nimport sys\nfrom wrinkletk_cli.main import main\nsys.argv = ['wrinkletk'] + " \
               + repr(list(args)) + "\nsys.exit(main())\n"
        cmd = [PY, "-c", code]
    return subprocess.run(cmd, cwd=cwd, env=e, capture_output=True, text=True, preexec_fn=preexec,
                          timeout=timeout)


def enospc_wrapper(folder: Path, budget: int) -> str:
    """Child-side patch: files opened for writing under ``folder`` get 'No space left on device'
    once ``budget`` bytes in total have been written there (the failing write is partial, as a
    real full disk does)."""
    return textwrap.dedent(f"""
        import builtins, errno, os
        _ROOT, _BUDGET, _n = os.path.realpath({str(folder)!r}), {budget}, [0]
        class _Full:
            def __init__(self, f): self._f = f
            def write(self, b):
                if _n[0] + len(b) > _BUDGET:
                    k = max(0, _BUDGET - _n[0]); self._f.write(b[:k]); _n[0] = _BUDGET
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
                _n[0] += len(b); return self._f.write(b)
            def __getattr__(self, a): return getattr(self._f, a)
            def __enter__(self): return self
            def __exit__(self, *e): self._f.close()
        def _wrap(f, path, mode):
            try: p = os.path.realpath(path)
            except TypeError: return f
            return _Full(f) if ('w' in mode or 'a' in mode) and p.startswith(_ROOT) else f
        _open, _fdopen = builtins.open, os.fdopen
        def open(file, mode='r', *a, **k): return _wrap(_open(file, mode, *a, **k), file, mode)
        def fdopen(fd, mode='r', *a, **k):
            f = _fdopen(fd, mode, *a, **k)
            try: path = os.readlink(f'/proc/self/fd/{{fd}}')
            except OSError: return f
            return _wrap(f, path, mode)
        builtins.open, os.fdopen = open, fdopen
    """)


def fsize_limit(nbytes):
    def pre():
        resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, nbytes))
    return pre


def snapshot(root: Path) -> dict:
    out = {}
    if root.exists():
        for p in sorted(root.rglob("*")):
            if p.is_file():
                out[str(p.relative_to(root))] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def file_complete(p: Path) -> str | None:
    """None if the file is complete for its type, else why not."""
    try:
        if p.suffix == ".npz":
            with np.load(p, allow_pickle=False) as z:
                for k in z.files:
                    z[k]
        elif p.suffix == ".json":
            json.loads(p.read_text())
        elif p.suffix == ".png":
            from PIL import Image

            with Image.open(p) as im:
                im.load()
        elif p.suffix == ".csv":
            list(csv.reader(p.open()))
        elif p.suffix == ".vtu":
            if not p.read_text().rstrip().endswith("</VTKFile>"):
                return "vtu not closed"
    except Exception as exc:  # noqa: BLE001 - any failure to read means incomplete
        return f"{type(exc).__name__}: {exc}"[:120]
    return None


def check_files(before: dict, root: Path, may_change=(), must_keep=True) -> tuple[bool, str]:
    after = snapshot(root)
    notes = []
    if must_keep:
        for k, h in before.items():
            if k in may_change:
                continue
            if k not in after:
                notes.append(f"{k} lost")
            elif after[k] != h:
                notes.append(f"{k} changed")
    for k in after:
        name = Path(k).name
        if TMP_RE.search(name):
            notes.append(f"temp file left: {k}")
        elif k not in before or k in may_change:
            why = file_complete(root / k)
            if why:
                notes.append(f"{k} incomplete ({why})")
    return (not notes), "; ".join(notes) if notes else "intact"


def judge(o: Outcome, r) -> None:
    o.rc = r.returncode
    o.stderr = r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ERR_RE.match(ln)]
    tb = "Traceback (most recent call last)" in r.stderr
    if r.returncode == 0:
        o.message = "(success)"
        o.clean = 0 in o.expect and not tb
    else:
        o.message = lines[0] if lines else (r.stderr.strip().splitlines() or ["(no stderr)"])[-1]
        o.clean = r.returncode in o.expect and len(lines) == 1 and not tb
    if tb:
        o.message = "TRACEBACK: " + o.message


def show(args) -> str:
    return "wrinkletk " + " ".join(a if re.fullmatch(r"[\w.,=/@:+\-\[\]]+", a) else repr(a) for a in args)


# ----------------------------------------------------------------------------------------------- cases
CASES = []


def case(group, full_only=False):
    def deco(f):
        CASES.append((f.__name__, group, full_only, f))
        return f
    return deco


def simple(o, w, args, **kw):
    before = snapshot(w)
    r = cli(args, w, **kw)
    judge(o, r)
    o.files_ok, o.files_note = check_files(before, w)


def scene_case(name, args, toml=None):
    def f(o, w):
        if toml is not None:
            (w / "scene.toml").write_text(toml)
        o.command = show(args)
        o.expect = (2,)
        simple(o, w, args)
    f.__name__ = name
    case("scene")(f)


scene_case("unknown_key_set", ["screen", "--set", "material.mu_ration=10"])
scene_case("unknown_key_file", ["screen", "scene.toml"], "[material]\nmu_ratio = 10.0\nstiffness = 3.0\n")
scene_case("unknown_section_file", ["screen", "scene.toml"], "[solver]\ntol = 1e-6\n")
scene_case("wrong_type_string", ["screen", "--set", "geometry.Lx='wide'"])
scene_case("wrong_type_eps_list", ["screen", "scene.toml"], "[loading]\neps_p = 'abc'\n")
scene_case("wrong_type_bool", ["screen", "--set", "output.fields=3"])
scene_case("out_of_range_mu", ["screen", "--set", "material.mu_ratio=0.5"])
scene_case("out_of_range_noise", ["screen", "--set", "imperfection.amplitude=-0.01"])
scene_case("nan_value", ["screen", "--set", "geometry.Ly=nan"])
scene_case("eps_not_increasing", ["screen", "--set", "loading.eps_p=[0.1, 0.05]"])
scene_case("sequential_without_stretch", ["screen", "--set", "loading.protocol='sequential'"])
scene_case("malformed_toml", ["screen", "scene.toml"], "[geometry\nLx = = 3\n")
scene_case("missing_scene_file", ["screen", "nope.toml"])
scene_case("scene_check_bad", ["scene", "check", "scene.toml"], "[geometry]\nLx = -1.0\n")
scene_case("bad_set_syntax", ["screen", "--set", "novalue"])
scene_case("fe_bad_scene", ["fe", "--set", "fe.element='hex27'", "--out", "x"])
scene_case("theory_bad_ratio", ["theory", "--mu-ratio", "-3"])
scene_case("sweep_bad_vary", ["sweep", "--vary", "material.mu_ratio", "--out", "sw"])


def good_field(path: Path, **over):
    ny, nx = 16, 16
    x = np.arange(nx) * 2.0
    y = np.arange(ny) * 2.0
    X, Y = np.meshgrid(x, y)
    d = dict(x=x, y=y, w=0.3 * np.cos(2 * np.pi * X / 8) * np.cos(2 * np.pi * Y / 8), periodic=True, eps_p=0.05,
             meta=json.dumps({"model": "synthetic"}))
    d.update(over)
    d = {k: v for k, v in d.items() if v is not None}
    np.savez(path, **d)
    return path


def npz_case(name, make, extra=()):
    def f(o, w):
        p = w / "field.npz"
        make(p)
        args = ["analyze", "field.npz", *extra]
        o.command = show(args) + f"   # {f.__doc__}"
        o.expect = (2,)
        simple(o, w, args)
    f.__name__ = name
    f.__doc__ = make.__doc__
    case("npz")(f)


def _random_bytes(p):
    """random bytes"""
    p.write_bytes(np.random.default_rng(0).bytes(3000))


def _truncated(p):
    """a valid npz cut in half"""
    good_field(p)
    b = p.read_bytes()
    p.write_bytes(b[: len(b) // 2])


def _empty(p):
    """empty file"""
    p.write_bytes(b"")


def _wrong_shape(p):
    """w (16, 15) vs x, y of 16"""
    good_field(p, w=np.zeros((16, 15)))


def _nan(p):
    """NaN in w"""
    w = np.ones((16, 16))
    w[3, 4] = np.nan
    good_field(p, w=w)


def _inf_coords(p):
    """inf in x"""
    x = np.arange(16) * 2.0
    x[5] = np.inf
    good_field(p, x=x)


def _missing_key(p):
    """no 'w' key"""
    good_field(p, w=None)


def _object_array(p):
    """pickled object array for w"""
    np.savez(p, x=np.arange(4.0), y=np.arange(4.0), w=np.array([None] * 16, dtype=object).reshape(4, 4),
             periodic=True, eps_p=0.05)


def _bad_meta(p):
    """meta that is not JSON"""
    good_field(p, meta="{not json")


def _single_array(p):
    """np.save of one array named .npz"""
    with open(p, "wb") as fh:
        np.save(fh, np.zeros((4, 4)))


def _zip_not_npz(p):
    """a zip of a text file"""
    with zipfile.ZipFile(p, "w") as z:
        z.writestr("hello.txt", "hi")


for _n, _m in [("npz_random_bytes", _random_bytes), ("npz_truncated", _truncated), ("npz_empty", _empty),
               ("npz_wrong_shape", _wrong_shape), ("npz_nan", _nan), ("npz_inf_coords", _inf_coords),
               ("npz_missing_key", _missing_key), ("npz_object_array", _object_array),
               ("npz_bad_meta", _bad_meta), ("npz_single_array", _single_array), ("npz_zip_not_npz", _zip_not_npz)]:
    npz_case(_n, _m)


@case("npz")
def analyze_missing_file(o, w):
    args = ["analyze", "missing.npz"]
    o.command, o.expect = show(args), (2,)
    simple(o, w, args)


@case("npz")
def analyze_folder_as_file(o, w):
    (w / "d.npz").mkdir()
    args = ["analyze", "d.npz"]
    o.command, o.expect = show(args), (2,)
    simple(o, w, args)


# --- an --out that exists
@case("out")
def screen_out_not_empty(o, w):
    (w / "r").mkdir()
    (w / "r" / "summary.json").write_text('{"precious": true}\n')
    (w / "r" / "notes.txt").write_text("my notes\n")
    args = ["screen", *SCREEN, "--out", "r"]
    o.command, o.expect = show(args) + "   # r/ holds summary.json, notes.txt", (2,)
    simple(o, w, args)


@case("out")
def screen_out_is_file(o, w):
    (w / "r").write_text("a file\n")
    args = ["screen", *SCREEN, "--out", "r"]
    o.command, o.expect = show(args) + "   # r is a file", (2,)
    simple(o, w, args)


@case("out")
def screen_out_empty_ok(o, w):
    (w / "r").mkdir()
    args = ["screen", *SCREEN, "--out", "r"]
    o.command, o.expect = show(args) + "   # empty folder: must succeed", (0,)
    simple(o, w, args)
    o.extra_ok = (w / "r" / "summary.json").is_file()
    o.extra_note = "" if o.extra_ok else "no summary.json written"


@case("out")
def fe_out_not_empty(o, w):
    (w / "r").mkdir()
    (w / "r" / "summary.json").write_text('{"precious": true}\n')
    args = ["fe", *FE, "--out", "r"]
    o.command, o.expect = show(args), (2,)
    simple(o, w, args)


@case("out")
def fe_out_is_file(o, w):
    (w / "r").write_text("a file\n")
    args = ["fe", *FE, "--out", "r"]
    o.command, o.expect = show(args), (2,)
    simple(o, w, args)


@case("out")
def fe_resume_without_checkpoint(o, w):
    (w / "r").mkdir()
    (w / "r" / "notes.txt").write_text("x\n")
    args = ["fe", *FE, "--out", "r", "--resume"]
    o.command, o.expect = show(args), (2,)
    simple(o, w, args)


@case("out")
def sweep_out_not_empty(o, w):
    (w / "sw").mkdir()
    (w / "sw" / "sweep.csv").write_text("precious\n")
    args = ["sweep", *SCREEN[:-1], "--vary", "material.mu_ratio=10,20", "--workers", "1", "--out", "sw"]
    o.command, o.expect = show(args), (2,)
    simple(o, w, args)


@case("out")
def analyze_plot_over_input(o, w):
    good_field(w / "field.npz")
    args = ["analyze", "field.npz", "--plot", "field.npz"]
    o.command, o.expect = show(args) + "   # the plot would replace the input", (2,)
    simple(o, w, args)


@case("out")
def analyze_plot_over_png(o, w):
    good_field(w / "field.npz")
    (w / "old.png").write_bytes(b"not really a png")
    args = ["analyze", "field.npz", "--plot", "old.png"]
    o.command = show(args) + "   # replacing a named PNG is allowed: atomic, complete"
    o.expect = (0,)
    before = snapshot(w)
    judge(o, cli(args, w))
    o.files_ok, o.files_note = check_files(before, w, may_change=("old.png",))


@case("out")
def analyze_plot_missing_folder(o, w):
    good_field(w / "field.npz")
    args = ["analyze", "field.npz", "--plot", "nodir/p.png"]
    o.command, o.expect = show(args), (2,)
    simple(o, w, args)


# --- full disk
@case("disk")
def screen_disk_full_rlimit(o, w):
    args = ["screen", *SCREEN, "--out", "r"]
    o.command, o.expect = show(args) + "   # RLIMIT_FSIZE 4 kB (EFBIG)", (1,)
    before = snapshot(w)
    judge(o, cli(args, w, preexec=fsize_limit(4000)))
    o.files_ok, o.files_note = check_files(before, w)


@case("disk")
def screen_disk_full_enospc(o, w):
    args = ["screen", *SCREEN, "--out", "r"]
    o.command, o.expect = show(args) + "   # ENOSPC after 12 kB, mid-file", (1,)
    (w / "r").mkdir()
    before = snapshot(w)
    judge(o, cli(args, w, wrapper=enospc_wrapper(w / "r", 12000)))
    o.files_ok, o.files_note = check_files(before, w)


@case("disk")
def analyze_plot_disk_full(o, w):
    good_field(w / "field.npz")
    (w / "plots").mkdir()
    args = ["analyze", "field.npz", "--plot", "plots/p.png"]
    o.command, o.expect = show(args) + "   # ENOSPC after 5 kB in the plot", (1,)
    before = snapshot(w)
    judge(o, cli(args, w, wrapper=enospc_wrapper(w / "plots", 5000)))
    o.files_ok, o.files_note = check_files(before, w)


# --- FE: killed mid-way, resumed; disk full mid-run, resumed; corrupt checkpoint
_FE_REF: dict = {}


def fe_reference(w: Path) -> Path:
    if "dir" not in _FE_REF:
        d = Path(tempfile.mkdtemp(prefix="fe_ref_", dir=w.parent))
        r = cli(["fe", *FE, "--out", str(d / "ref")], d)
        if r.returncode != 0:
            raise RuntimeError("FE reference run failed: " + r.stderr[-500:])
        _FE_REF["dir"] = d / "ref"
    return _FE_REF["dir"]


def same_as_reference(ref: Path, cut: Path) -> tuple[bool, str]:
    try:
        a = json.loads((ref / "summary.json").read_text())
        b = json.loads((cut / "summary.json").read_text())
    except (OSError, ValueError) as exc:
        return False, f"no result after resume ({exc})"
    if len(a["snapshots"]) != len(b["snapshots"]):
        return False, "snapshot count differs"
    worst = 0.0
    for sa, sb in zip(a["snapshots"], b["snapshots"]):
        if not np.isclose(sa["energy"], sb["energy"], rtol=1e-10):
            return False, f"energy {sb['energy']} vs {sa['energy']}"
        with np.load(ref / Path(sa["field"]).name) as za, np.load(cut / Path(sb["field"]).name) as zb:
            worst = max(worst, float(np.max(np.abs(za["w"] - zb["w"]))))
    return worst <= 1e-10, f"resumed = uninterrupted (max |dw| {worst:.1e})"


@case("resume")
def fe_stop_then_resume(o, w):
    ref = fe_reference(w)
    a1 = ["fe", *FE, "--out", "cut"]
    o.command = show(a1) + " cut after 3 increments (a progress callback that raises), then again with --resume"
    o.expect = (1,)
    stop3 = ("from wrinkletk.errors import SolverError\nfrom wrinkletk.fe import model as _m\n_init = _m.FEModel.__init__\n"
             "def _patched(self, scene, progress=None, **kw):\n    n = [0]\n"
             "    def p(msg):\n        print(msg, file=__import__('sys').stderr)\n"
             "        n[0] += msg.startswith('fe: step ')\n"
             "        if n[0] >= 3: raise SolverError('stopped after 3 increments')\n"
             "    _init(self, scene, progress=p, **kw)\n_m.FEModel.__init__ = _patched\n")
    judge(o, cli(a1, w, wrapper=stop3))
    o.files_ok, o.files_note = check_files({}, w)
    has_ckpt = (w / "cut" / "checkpoint.npz").is_file() and not (w / "cut" / "summary.json").exists()
    r = cli([*a1, "--resume"], w)
    ok, note = same_as_reference(ref, w / "cut")
    o.extra_ok = has_ckpt and r.returncode == 0 and ok
    o.extra_note = (("" if has_ckpt else "no checkpoint after the stop; ")
                    + (f"resume exit {r.returncode}; " if r.returncode else "") + note)


@case("resume")
def fe_sigkill_then_resume(o, w):
    """A real kill (SIGKILL) once the second checkpoint exists, then --resume."""
    ref = fe_reference(w)
    a1 = ["fe", *FE, "--out", "cut"]
    o.command = show(a1) + " killed by SIGKILL mid-run, then --resume"
    o.expect = (-signal.SIGKILL,)
    p = subprocess.Popen([PY, "-m", "wrinkletk_cli.main", *a1], cwd=w, stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, text=True, env=dict(os.environ, MPLBACKEND="Agg"))
    ck = w / "cut" / "checkpoint.npz"
    t0, seen = time.time(), None
    while p.poll() is None and time.time() - t0 < 600:
        if ck.is_file():
            m = ck.stat().st_mtime_ns
            if seen is None:
                seen = m
            elif m != seen:
                break
        time.sleep(0.05)
    p.send_signal(signal.SIGKILL)
    err = p.communicate()[1]
    o.rc = p.returncode
    o.message = "(killed)" if p.returncode == -signal.SIGKILL else f"finished before the kill: {err[-100:]}"
    o.clean = p.returncode == -signal.SIGKILL
    o.files_ok, o.files_note = check_files({}, w)
    r = cli([*a1, "--resume"], w)
    ok, note = same_as_reference(ref, w / "cut")
    o.extra_ok = r.returncode == 0 and ok
    o.extra_note = (f"resume exit {r.returncode}: {r.stderr[-200:]}; " if r.returncode else "") + note


@case("resume")
def fe_disk_full_enospc(o, w):
    """Disk full after 150 kB (mid-run), then --resume once space is back: same result."""
    ref = fe_reference(w)
    (w / "cut").mkdir()
    a1 = ["fe", *FE, "--out", "cut"]
    o.command = show(a1) + "   # ENOSPC after 150 kB, then --resume"
    o.expect = (1,)
    judge(o, cli(a1, w, wrapper=enospc_wrapper(w / "cut", 150_000)))
    o.files_ok, o.files_note = check_files({}, w)
    if not (w / "cut" / "checkpoint.npz").is_file():
        o.extra_ok, o.extra_note = False, "no checkpoint to resume from"
        return
    r = cli([*a1, "--resume"], w)
    ok, note = same_as_reference(ref, w / "cut")
    o.extra_ok = r.returncode == 0 and ok
    o.extra_note = (f"resume exit {r.returncode}: {r.stderr.strip().splitlines()[-1:]}; " if r.returncode else "") + note


@case("resume")
def fe_resume_corrupt_checkpoint(o, w):
    (w / "cut").mkdir()
    (w / "cut" / "checkpoint.npz").write_bytes(b"PK\x03\x04 garbage, not a zip")
    a1 = ["fe", *FE, "--out", "cut", "--resume"]
    o.command, o.expect = show(a1) + "   # checkpoint.npz corrupt", (2,)
    simple(o, w, a1)


# --- issue 17 (face helper): refusals before work -------------------------------------------------------
@case("issue17")
def screen_box_too_large_for_memory(o, w):
    args = ["screen", "--set", "geometry.Lx=1e6", "--set", "geometry.Ly=1e6", "--out", "r"]
    o.command, o.expect = show(args) + "   # a grid of ~1e12 points: refused before any allocation", (2,)
    simple(o, w, args)


@case("issue17")
def screen_box_1e300(o, w):
    args = ["screen", "--set", "geometry.Lx=1e300", "--set", "geometry.Ly=1e300"]
    o.command, o.expect = show(args) + "   # was a hang in fft_friendly", (2,)
    simple(o, w, args)


@case("issue17")
def screen_out_empty_name(o, w):
    (w / "keep.txt").write_text("x\n")
    args = ["screen", *SCREEN, "--out", ""]
    o.command, o.expect = show(args) + "   # an empty --out in a non-empty folder", (2,)
    simple(o, w, args)


@case("issue17")
def screen_out_under_a_file(o, w):
    (w / "f").write_text("a file\n")
    args = ["screen", *SCREEN, "--out", "f/sub"]
    o.command, o.expect = show(args), (2,)
    simple(o, w, args)


@case("issue17")
def screen_out_unwritable(o, w):
    args = ["screen", *SCREEN, "--out", "/proc/wrinkletk-out"]
    o.command, o.expect = show(args) + "   # nowhere to write: refused before the run", (2,)
    simple(o, w, args)


@case("issue17")
def demo_out_not_empty(o, w):
    (w / "d").mkdir()
    (w / "d" / "precious.txt").write_text("x\n")
    args = ["demo", "--out", "d", "--quiet"]
    o.command, o.expect = show(args), (2,)
    simple(o, w, args)


@case("issue17")
def sweep_key_given_twice(o, w):
    args = ["sweep", *SCREEN[:-1], "--vary", "material.mu_ratio=5,10", "--vary", "material.mu_ratio=20",
            "--workers", "1", "--out", "sw"]
    o.command, o.expect = show(args), (2,)
    simple(o, w, args)


@case("issue17")
def screen_box_smaller_than_a_wavelength(o, w):
    args = ["screen", "--set", "geometry.Lx=40", "--set", "geometry.Ly=40", "--set", "material.mu_ratio=1e6"]
    o.command, o.expect = show(args) + "   # the onset wavelength is 435 h", (2,)
    simple(o, w, args)


@case("issue17")
def theory_no_onset_soft_film(o, w):
    args = ["theory", "--mu-ratio", "1.5", "--K-over-mu", "1.1"]
    o.command, o.expect = show(args) + "   # says what to change", (2,)
    simple(o, w, args)


@case("issue17")
def theory_no_onset_thin_substrate(o, w):
    args = ["theory", "--mu-ratio", "1e6", "--depth", "0.5"]
    o.command, o.expect = show(args) + "   # says what to change", (2,)
    simple(o, w, args)



# --- issue 17 (face2 helper): resume of a broken checkpoint, a file that is not a field file -------------
def _broken_copy(w: Path, name: str) -> Path:
    """A finished FE reference run copied to ``w/name`` without its summary (a run to resume)."""
    import shutil

    cut = w / name
    shutil.copytree(fe_reference(w), cut)
    (cut / "summary.json").unlink()
    return cut


@case("issue17")
def fe_resume_nonfinite_checkpoint(o, w):
    cut = _broken_copy(w, "cut")
    with np.load(cut / "checkpoint.npz") as z:
        u, meta = z["u"].copy(), z["meta"]
    u[0, 2] = np.nan
    np.savez(cut / "checkpoint.npz", u=u, meta=meta)
    args = ["fe", *FE, "--out", "cut", "--resume"]
    o.command, o.expect = show(args) + "   # a NaN in the checkpoint's u", (2,)
    simple(o, w, args)


@case("issue17")
def fe_resume_missing_snapshot_file(o, w):
    cut = _broken_copy(w, "cut")
    (cut / "snapshot_000.npz").unlink()
    args = ["fe", *FE, "--out", "cut", "--resume"]
    o.command, o.expect = show(args) + "   # snapshot_000.npz of the checkpoint deleted", (2,)
    simple(o, w, args)


@case("issue17")
def analyze_a_text_file(o, w):
    (w / "notes.txt").write_text("not a field file\n")
    args = ["analyze", "notes.txt"]
    o.command, o.expect = show(args) + "   # says it is not a wrinkletk field file", (2,)
    simple(o, w, args)

# ----------------------------------------------------------------------------------------------- driver
def run_cases(names=None, full=False, scratch: Path | None = None, progress=True) -> list[Outcome]:
    scratch = Path(scratch or tempfile.mkdtemp(prefix="wrinkletk_faults_"))
    outs = []
    for name, group, full_only, f in CASES:
        if names is not None and name not in names:
            continue
        if names is None and full_only and not full:
            continue
        w = scratch / name
        w.mkdir(parents=True, exist_ok=True)
        o = Outcome(name, group, "", ())
        t = time.perf_counter()
        try:
            f(o, w)
        except subprocess.TimeoutExpired:
            o.message, o.clean = "timeout", False
        o.seconds = time.perf_counter() - t
        outs.append(o)
        if progress:
            st = "ok" if o.passed else ("known failure" if name in KNOWN else "FAILED")
            print(f"  {name}: {st} (exit {o.rc}, {o.seconds:.1f} s) {o.message[:110]}", file=sys.stderr, flush=True)
    return outs


def status(o: Outcome) -> str:
    if o.passed:
        return "fixed (remove from KNOWN)" if o.name in KNOWN else "pass"
    return "KNOWN FAILURE" if o.name in KNOWN else "FAIL"


def md_cell(s: str) -> str:
    return s.replace("|", "\\|").replace("\n", " ")


def write_report(outs: list[Outcome], out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    rows = [{"case": o.name, "group": o.group, "command": o.command, "expected_exit": "/".join(map(str, o.expect)),
             "exit": o.rc, "message": o.message, "clean_error": o.clean, "files": o.files_note,
             "files_intact": o.files_ok, "extra": o.extra_note, "status": status(o), "seconds": round(o.seconds, 1)}
            for o in outs]
    with open(out / "faults.csv", "w", newline="") as fh:
        wr = csv.DictWriter(fh, fieldnames=list(rows[0]))
        wr.writeheader()
        wr.writerows(rows)
    n_pass = sum(o.passed for o in outs)
    known = [o for o in outs if not o.passed and o.name in KNOWN]
    bad = [o for o in outs if not o.passed and o.name not in KNOWN]
    L = ["# Faults and bad input (issue 6 item 6)", "",
         "Every case runs the real command line as a subprocess in a scratch folder (`validation/faults.py`). "
         "A case passes when the exit code is the expected one (2 bad input, 1 failure), stderr has exactly one "
         "`wrinkletk CMD: error|solver failed: ...` line and no traceback, and the folder is intact: files that "
         "existed are byte-identical, no temporary file is left, every new file is complete (npz loads, JSON "
         "parses, PNG decodes). Resume cases also require the resumed FE result to equal an uninterrupted run "
         "(energies to 1e-10, fields to 1e-10 h).", "",
         f"**{n_pass}/{len(outs)} pass, {len(known)} known failures (bugs below), {len(bad)} unexpected failures.**",
         "", "| case | command | exit (expected) | message | files | status |", "|---|---|---|---|---|---|"]
    for o, r in zip(outs, rows):
        files = r["files"] + (f"; {r['extra']}" if r["extra"] else "")
        L.append(f"| {o.name} | `{md_cell(o.command)}` | {o.rc} ({r['expected_exit']}) | {md_cell(o.message[:160])} "
                 f"| {md_cell(files)} | {r['status']} |")
    if known:
        L += ["", "## Known failures: bugs in code this check does not own", ""]
        for o in known:
            L.append(f"- **{o.name}**: {KNOWN[o.name]}. Reproducer: `{md_cell(o.command)}` (exit {o.rc}; "
                     f"{md_cell(o.message[:200])}; files: {md_cell(o.files_note)})")
    if bad:
        L += ["", "## Unexpected failures", ""] + [f"- **{o.name}**: exit {o.rc}, {md_cell(o.message[:200])}; "
                                                   f"files: {md_cell(o.files_note)} {md_cell(o.extra_note)}"
                                                   for o in bad]
    (out / "README.md").write_text("\n".join(L) + "\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="validation/report/faults")
    ap.add_argument("--full", action="store_true", help="also the cases marked full_only (none at present)")
    ap.add_argument("--only", help="comma-separated case names")
    ap.add_argument("--strict", action="store_true", help="known failures fail the exit code too")
    a = ap.parse_args(argv)
    names = set(a.only.split(",")) if a.only else None
    with tempfile.TemporaryDirectory(prefix="wrinkletk_faults_") as d:
        outs = run_cases(names, a.full, Path(d))
    write_report(outs, Path(a.out))
    bad = [o for o in outs if not o.passed and (a.strict or o.name not in KNOWN)]
    known = [o for o in outs if not o.passed and o.name in KNOWN]
    print(f"faults: {sum(o.passed for o in outs)}/{len(outs)} pass, {len(known)} known failures "
          f"({', '.join(o.name for o in known)}), {len([o for o in outs if not o.passed and o.name not in KNOWN])} "
          f"unexpected; report {Path(a.out) / 'README.md'}")
    for o in bad:
        print(f"FAILED: {o.name}: exit {o.rc}: {o.message[:200]} | files: {o.files_note} {o.extra_note}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
