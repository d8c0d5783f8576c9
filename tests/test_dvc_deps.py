"""Each dvc.yaml stage lists exactly the code its command runs.

The import closure of a stage's file under stages/ (every ``import`` of prefpipe or stages
modules, function-level ones included, followed transitively, package ``__init__`` files
included) must be covered by the stage's ``deps``, and every code file it lists must be in that
closure: then editing one stage's code re-runs that stage and what follows, nothing else.
After changing imports, ``python -m tests.test_dvc_deps --write`` rewrites the code entries of
every stage's ``deps`` in dvc.yaml (data and template entries are kept).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest
import yaml

from tests.conftest import ROOT

CODE_ROOTS = ("prefpipe", "stages")


def _module_file(name: str) -> Path | None:
    base = ROOT.joinpath(*name.split("."))
    if base.with_suffix(".py").is_file():
        return base.with_suffix(".py")
    if (base / "__init__.py").is_file():
        return base / "__init__.py"
    return None


def _package_inits(name: str) -> list[Path]:
    parts = name.split(".")
    return [
        p for i in range(1, len(parts)) if (p := ROOT.joinpath(*parts[:i], "__init__.py")).is_file()
    ]


DYNAMIC = {
    "prefpipe/tasks/__init__.py": "prefpipe/tasks",
    "prefpipe/registration.py": "prefpipe/envs",
}
"""Modules that import a whole package at run time: the task registry loads every task, and
Gymnasium loads prefpipe's envs from the entry points registered on ``import prefpipe``."""


def _nodes(tree: ast.AST):
    """Every node, except inside ``if TYPE_CHECKING:`` (those imports never run)."""
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            yield from (n for child in node.orelse for n in [child, *_nodes(child)])
            continue
        yield node
        yield from _nodes(node)


def _imports(path: Path) -> set[str]:
    """Names of the project modules ``path`` imports (``from a import b``: a.b if a module)."""
    rel = path.relative_to(ROOT).with_suffix("")
    package = list(rel.parts[:-1])  # a module and an __init__ both resolve from their folder
    required: set[str] = set()  # modules named by an import: they must exist
    maybe: set[str] = set()  # ``from a import b``: b is a module of a, or a name in it
    for node in _nodes(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            required.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                mod = ".".join([*base, *([node.module] if node.module else [])])
            else:
                mod = node.module or ""
            required.add(mod)
            maybe.update(f"{mod}.{a.name}" for a in node.names)
    folder = DYNAMIC.get(str(path.relative_to(ROOT)))
    if folder:
        required.update(
            str(m.relative_to(ROOT).with_suffix("")).replace("/", ".")
            for m in (ROOT / folder).glob("*.py")
        )
    ours = {m for m in required if m.split(".")[0] in CODE_ROOTS}
    missing = sorted(m for m in ours if not _module_file(m))
    assert not missing, f"{path}: imports project modules that do not exist: {missing}"
    return ours | {m for m in maybe if m.split(".")[0] in CODE_ROOTS and _module_file(m)}


def closure(entry: Path) -> set[Path]:
    """Every project file that running ``entry`` imports, ``entry`` included."""
    seen: set[Path] = set()
    todo = [entry]
    while todo:
        f = todo.pop()
        if f in seen:
            continue
        seen.add(f)
        for mod in _imports(f):
            todo += [_module_file(mod), *_package_inits(mod)]  # type: ignore[list-item]
    return {f.relative_to(ROOT) for f in seen}


def _is_code(dep: str) -> bool:
    path = ROOT / dep
    return dep.endswith(".py") or (path.is_dir() and any(path.rglob("*.py")))


def needed_deps(entry: Path) -> list[str]:
    """The code entries a stage needs: its closure, with a package folder named once when every
    module in it is used (``prefpipe/tasks``)."""
    files = {str(f) for f in closure(entry)}
    out = set(files)
    for init in sorted(f for f in files if f.endswith("/__init__.py")):
        folder = init.rsplit("/", 1)[0]
        modules = {str(m.relative_to(ROOT)) for m in (ROOT / folder).rglob("*.py")}
        if folder.count("/") >= 1 and modules <= files:
            out = {f for f in out if not f.startswith(f"{folder}/")} | {folder}
    return sorted(out)


def _stage_deps() -> dict[str, tuple[Path, list[str]]]:
    stages = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]
    out = {}
    for name, st in stages.items():
        body = st.get("do", st)
        m = re.search(r"^python -m stages\.cli ([a-z-]+(?: [a-z-]+)?)", body["cmd"])
        assert m, f"dvc.yaml: stage {name}: its cmd does not run `python -m stages.cli`"
        from stages.cli import _modules

        (module,) = _modules(m.group(1).split())
        entry = ROOT / "stages" / f"{module}.py"
        out[name] = (entry, [d for d in body.get("deps", []) if _is_code(d)])
    return out


def _covered(f: Path, deps: list[str]) -> bool:
    return any(f == Path(d) or Path(d) in f.parents for d in deps)


@pytest.mark.parametrize("stage", sorted(_stage_deps()))
def test_stage_deps_are_its_import_closure(stage: str) -> None:
    entry, deps = _stage_deps()[stage]
    files = closure(entry)
    missing = sorted(str(f) for f in files if not _covered(f, deps))
    assert not missing, f"dvc.yaml: stage {stage} runs these but does not list them: {missing}"
    extra = [d for d in deps if not any(_covered(f, [d]) for f in files)]
    assert deps == needed_deps(entry), (
        f"dvc.yaml: stage {stage}: write `python -m tests.test_dvc_deps --write`"
    )
    assert not extra, f"dvc.yaml: stage {stage} lists code it never imports: {extra}"


def test_closure_follows_function_level_and_from_imports(tmp_path: Path) -> None:
    files = closure(ROOT / "stages" / "sweep.py")
    assert Path("prefpipe/pipeline/sweep.py") in files
    assert Path("prefpipe/training.py") in files  # imported by prefpipe/pipeline/sweep.py
    assert Path("prefpipe/pipeline/__init__.py") in files
    assert not any(str(f).startswith("prefpipe/report/") for f in files)


def write_deps(path: Path) -> None:
    """Rewrites each stage's code deps in dvc.yaml (a block list, code first, then the rest)."""
    lines = path.read_text().splitlines()
    stages = _stage_deps()
    out: list[str] = []
    stage = None
    i = 0
    while i < len(lines):
        line = lines[i]
        if re.match(r"^  [a-z_]+:$", line):
            stage = line.strip()[:-1]
        m = re.match(r"^(\s*)deps:(.*)$", line)
        if not m or stage not in stages:
            out.append(line)
            i += 1
            continue
        indent, inline = m.group(1), m.group(2).strip()
        if inline:
            items = [x.strip() for x in inline.strip("[]").split(",") if x.strip()]
            i += 1
        else:
            items, i = [], i + 1
            while i < len(lines) and lines[i].startswith(f"{indent}  - "):
                items.append(lines[i].split("- ", 1)[1].strip())
                i += 1
        keep = [x for x in items if not _is_code(x) and not x.startswith("DEPS_")]
        out.append(f"{indent}deps:")
        out += [f"{indent}  - {d}" for d in [*needed_deps(stages[stage][0]), *keep]]
    path.write_text("\n".join(out) + "\n")


if __name__ == "__main__":
    import sys

    if "--write" in sys.argv:
        write_deps(ROOT / "dvc.yaml")
    for name, (entry, _) in sorted(_stage_deps().items()):
        print(f"{name}: {', '.join(needed_deps(entry))}")
