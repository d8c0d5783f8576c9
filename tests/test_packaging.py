"""pyproject.toml installs every package of the library, and the stage commands not as a
generic top-level ``stages`` package."""

from __future__ import annotations

import tomllib

from tests.conftest import ROOT


def test_every_library_package_is_listed_and_stages_is_namespaced() -> None:
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(cfg["packages"])
    found = {
        ".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "prefpipe").rglob("__init__.py")
    }
    assert found <= listed, f"pyproject.toml [tool.setuptools] packages lacks {found - listed}"
    assert "stages" not in listed and cfg["package-dir"] == {"prefpipe_stages": "stages"}
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts["prefpipe"] == "prefpipe_stages.cli:main"
