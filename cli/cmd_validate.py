"""``wrinkletk validate {--quick,--full} [--out DIR] [--suite DIR] [--only NAME]``.

Runs the checks listed in the repository's ``validation/suite.toml`` (each a script that
writes its own report and exits non-zero when an acceptance check fails), logs each
run, and writes an index ``README.md`` plus ``summary.json`` into the report folder
(default ``./wrinkletk-validate`` for --quick, ``./wrinkletk-validate-full`` for --full, both
ignored by git; the committed reference reports ``validation/report`` and ``validation/report-full``
are refreshed only when named with --out).  What the checks reuse between runs (FE equilibria,
FE onset rows) is cached outside the report, in ``validation/.cache`` (validation/README.md,
"Caches").  Exit code 0 when every check passed, 1 otherwise.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import tomllib
from pathlib import Path

from wrinkletk.errors import InputError

MARKER = ".wrinkletk-report"  # identifies a folder written by this command (safe to refresh)
DEFAULT_OUT = {"quick": "wrinkletk-validate", "full": "wrinkletk-validate-full"}  # in the working directory


def register(sub) -> None:
    p = sub.add_parser("validate", help="run the validation suite and write its report",
                       description="Run the validation suite (validation/suite.toml) and write the report.")
    mode = p.add_mutually_exclusive_group(required=True)
    mode.add_argument("--quick", action="store_true", help="the quick suite (about 15 minutes here)")
    mode.add_argument("--full", action="store_true", help="the paper-size suite (hours)")
    p.add_argument("--out", metavar="DIR", help=f"report folder (default: ./{DEFAULT_OUT['quick']} for --quick, "
                   f"./{DEFAULT_OUT['full']} for --full; the committed reports are SUITE/report and "
                   "SUITE/report-full)")
    p.add_argument("--suite", metavar="DIR", help="folder with suite.toml (default: ./validation or the "
                   "repository's validation/ folder)")
    p.add_argument("--only", action="append", default=[], metavar="NAME", help="run only this check (repeatable)")
    p.set_defaults(func=run)


def find_suite(explicit: str | None) -> Path:
    candidates = [Path(explicit)] if explicit else [Path.cwd() / "validation",
                                                     Path(__file__).resolve().parent.parent / "validation"]
    for c in candidates:
        if (c / "suite.toml").is_file():
            return c
    where = explicit or "./validation"
    raise InputError(f"--suite = {where!r}: no suite.toml found; run from the repository root "
                     "(the validation scripts live in its validation/ folder) or pass --suite DIR")


def load_suite(folder: Path) -> list[dict]:
    try:
        data = tomllib.loads((folder / "suite.toml").read_text())
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{folder / 'suite.toml'}: not valid TOML: {exc}") from None
    checks = data.get("check", [])
    for c in checks:
        for key in ("name", "title", "script"):
            if key not in c:
                raise InputError(f"{folder / 'suite.toml'}: check {c.get('name', '?')!r} lacks '{key}'")
    return checks


def run(args) -> int:
    suite = find_suite(args.suite)
    mode = "quick" if args.quick else "full"
    checks = [c for c in load_suite(suite) if mode in c]
    if args.only:
        names = {c["name"] for c in checks}
        for n in args.only:
            if n not in names:
                raise InputError(f"--only {n!r}: no such check in {mode} mode (available: {', '.join(sorted(names))})")
        checks = [c for c in checks if c["name"] in args.only]
    out = Path(args.out or DEFAULT_OUT[mode])
    if out.exists() and any(out.iterdir()) and not (out / MARKER).exists():
        raise InputError(f"--out = '{out}': exists and was not written by 'wrinkletk validate'; "
                         "choose a new or empty folder")
    out.mkdir(parents=True, exist_ok=True)
    (out / MARKER).write_text("written by wrinkletk validate\n")
    logs = out / "logs"
    logs.mkdir(exist_ok=True)

    results = []
    for c in checks:
        argv = [a.replace("{out}", str(out)) for a in c[mode]]
        cmd = [sys.executable, str(suite / c["script"])] + argv
        print(f"validate: {c['name']}: {c['title']} ...", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        env = dict(os.environ, MPLBACKEND="Agg")
        with open(logs / f"{c['name']}.log", "w") as log:
            rc = subprocess.call(cmd, stdout=log, stderr=subprocess.STDOUT, env=env)
        dt = time.perf_counter() - t0
        status = "passed" if rc == 0 else f"FAILED (exit {rc})"
        print(f"validate: {c['name']}: {status} in {dt:.0f} s", file=sys.stderr, flush=True)
        results.append(dict(name=c["name"], title=c["title"], status=status, seconds=round(dt, 1),
                            log=str((logs / f"{c['name']}.log").relative_to(out))))

    if args.only and (out / "summary.json").exists():
        # keep the other checks' last results in the index
        try:
            prev = json.loads((out / "summary.json").read_text())
        except (OSError, json.JSONDecodeError):
            prev = {}
        if prev.get("mode") == mode:
            ran = {r["name"] for r in results}
            order = [c["name"] for c in load_suite(suite) if mode in c]
            merged = {r["name"]: r for r in prev.get("checks", []) if r["name"] not in ran}
            merged.update({r["name"]: r for r in results})
            results = [merged[n] for n in order if n in merged]
    lines = [f"# wrinkletk validation report ({mode})", "",
             "Written by `wrinkletk validate --" + mode + "`; each check's own report is in its folder, "
             "its output in `logs/`.", "", "| check | what | status | time (s) | log |", "|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| {r['name']} | {r['title']} | {r['status']} | {r['seconds']} | [{r['log']}]({r['log']}) |")
    (out / "README.md").write_text("\n".join(lines) + "\n")
    (out / "summary.json").write_text(json.dumps({"mode": mode, "checks": results}, indent=2) + "\n")
    failed = [r for r in results if r["status"] != "passed" and (not args.only or r["name"] in args.only)]
    print(f"validate: {len(results) - len(failed)}/{len(results)} checks passed; report {out / 'README.md'}",
          file=sys.stderr)
    return 1 if failed else 0
