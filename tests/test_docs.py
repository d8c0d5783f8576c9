"""The README is a user guide; no tracked file names a machine-local folder."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATE = re.compile(r"\b20\d\d-\d\d-\d\d\b")
COMMIT = re.compile(r"\b(?=[0-9a-f]*[a-f])(?=[0-9a-f]*[0-9])[0-9a-f]{7,40}\b")
LOCAL = re.compile(r"(?<![\w.])/(?:work|tmp|root|home)/\w")


def test_the_readme_is_a_short_guide_without_dates_or_commits() -> None:
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 250
    assert DATE.findall(text) == [] and COMMIT.findall(text) == []
    for section in ("## Label with people", "## Add a task", "## Scale out", "## Profiles"):
        anchor = section[3:].lower().replace(" ", "-")
        assert section in text and f"(#{anchor})" in text  # in the table of contents


def test_no_tracked_file_names_a_machine_local_path() -> None:
    files = subprocess.run(
        ["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    hits = []
    for name in files:
        path = ROOT / name
        if name.startswith("tests/") or not path.is_file() or path.stat().st_size > 2_000_000:
            continue
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            continue
        hits += [f"{name}: {m.group(0)}" for m in LOCAL.finditer(text)]
    assert hits == []
