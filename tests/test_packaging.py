"""pyproject.toml lists its packages explicitly (the CLI lives in cli/ as wrinkletk_cli): every package
folder of the library must be listed, or a non-editable install (the README's ``pip install .``)
misses it."""

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_every_library_package_is_listed_in_pyproject():
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(conf["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "wrinkletk").rglob("__init__.py")}
    assert found <= listed, f"missing in pyproject.toml [tool.setuptools] packages: {sorted(found - listed)}"
    assert "wrinkletk_cli" in listed and conf["package-dir"]["wrinkletk_cli"] == "cli"
