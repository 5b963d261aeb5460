"""The layout's rules (docs/design.md, "Map"): which package may import which, commands that nothing
imports, the size limits, and one definition per class name."""

from __future__ import annotations

import ast
from collections import Counter
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("kobuki", "onboard", "offline")

# Inside each package, a part may import only itself and the parts listed before it (docs/design.md).
ORDER = {
    "kobuki": ("kobuki.errors", "kobuki.protocol", "kobuki.kinematics", "kobuki.driver", "kobuki.emulator",
               "kobuki.cli"),
    "onboard": ("onboard.errors", "onboard.contract", "onboard.config", "onboard.clocks", "onboard.camera",
                "onboard.perception", "onboard.control", "onboard.daemon", "onboard.cli"),
    "offline": ("offline.world", "offline.tools", "offline.learning", "offline.sweep", "offline.mujoco",
                "offline.sil", "offline.cli"),
}
MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 60
MAX_MODULES_PER_FOLDER = 10  # not counting __init__.py
# Where docs/design.md says why a limit does not hold.
LONG_MODULES: dict[str, str] = {}
LONG_FUNCTIONS: dict[str, str] = {}


def modules():
    for package in PACKAGES:
        yield from sorted((ROOT / package).rglob("*.py"))


def dotted(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def part_of(name: str) -> str | None:
    """The part of ORDER a dotted module name belongs to."""
    top = name.split(".")[0]
    for part in ORDER.get(top, ()):
        if name == part or name.startswith(part + "."):
            return part
    return None


def first_party_imports(path: Path) -> set[str]:
    """Every first-party module `path` imports, at the top or inside a function."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return {n for n in names if n.split(".")[0] in PACKAGES and part_of(n)}


def test_every_module_belongs_to_a_part_of_the_map():
    assert [str(p) for p in modules() if dotted(p) not in PACKAGES and part_of(dotted(p)) is None] == []


def test_parts_import_only_the_parts_below_them():
    rank = {part: (package, i) for package, parts in ORDER.items() for i, part in enumerate(parts)}
    layer = {package: i for i, package in enumerate(PACKAGES)}
    wrong = []
    for path in modules():
        here = part_of(dotted(path))
        if here is None:
            continue
        for name in first_party_imports(path):
            there = part_of(name)
            (p_here, i_here), (p_there, i_there) = rank[here], rank[there]
            if layer[p_there] > layer[p_here] or (p_there == p_here and i_there > i_here):
                wrong.append(f"{path.relative_to(ROOT)} imports {name}")
    assert wrong == []


def test_nothing_imports_a_command_module():
    commands = {dotted(p) for p in modules() if p.parent.name == "cli" and p.name != "__init__.py"}
    importers = [
        f"{path.relative_to(ROOT)} imports {name}"
        for path in modules() if path.name != "__init__.py" or path.parent.name != "cli"
        for name in first_party_imports(path) if name in commands or name.rsplit(".", 1)[0] in commands
    ]
    assert importers == []


def test_no_module_is_over_the_line_limit():
    lines = {str(p.relative_to(ROOT)): len(p.read_text().splitlines()) for p in modules()}
    long = {name: n for name, n in lines.items() if n > MAX_MODULE_LINES}
    assert {k: v for k, v in long.items() if k not in LONG_MODULES} == {}


def test_no_function_is_over_the_line_limit():
    long = {}
    for path in modules():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                first = min([node.lineno, *(d.lineno for d in node.decorator_list)])
                if (n := node.end_lineno - first + 1) > MAX_FUNCTION_LINES:
                    long[f"{path.relative_to(ROOT)}:{node.name}"] = n
    assert {k: v for k, v in long.items() if k not in LONG_FUNCTIONS} == {}


@pytest.mark.parametrize("package", PACKAGES)
def test_no_folder_holds_more_than_ten_modules(package):
    folders = Counter(p.parent for p in (ROOT / package).rglob("*.py") if p.name != "__init__.py")
    assert {str(f.relative_to(ROOT)): n for f, n in folders.items() if n > MAX_MODULES_PER_FOLDER} == {}


def test_no_class_name_is_defined_twice():
    where: dict[str, list[str]] = {}
    for path in modules():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef):
                where.setdefault(node.name, []).append(str(path.relative_to(ROOT)))
    assert {name: places for name, places in where.items() if len(places) > 1} == {}
