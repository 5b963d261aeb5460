"""The `racer` command's table and the layering rule (kobuki <- onboard <- offline, never upward)."""

import ast
import importlib
import subprocess
import sys
from pathlib import Path

import pytest

from onboard.cli import COMMANDS, build_parser, main

ROOT = Path(__file__).resolve().parents[1]


def test_help_lists_every_subcommand(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--help"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    for name in COMMANDS:
        assert name in out


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_subcommand_module_exposes_its_parser_and_runner(name):
    module = importlib.import_module(COMMANDS[name][0])
    assert callable(module.add_arguments) and callable(module.run)


def test_an_offline_subcommand_without_its_extra_names_the_extra():
    # torch made unimportable, as on the robot's install
    code = (
        "import sys; sys.modules['torch'] = None; "
        "from onboard.cli import main; sys.exit(main(['train', '--help']))"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 3
    assert proc.stderr.strip().count("\n") == 0 and "pip install 'aruco-racer[offline]'" in proc.stderr
    assert "Traceback" not in proc.stderr


def _imported_top_levels(package: str) -> set[str]:
    names = set()
    for path in (ROOT / package).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names.update(alias.name.split(".")[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
    return names


def test_kobuki_imports_only_the_standard_library_and_pyserial():
    third_party = _imported_top_levels("kobuki") - set(sys.stdlib_module_names) - {"kobuki", "__future__"}
    assert third_party <= {"serial"}, third_party


def test_onboard_never_imports_torch_or_the_offline_half():
    imported = _imported_top_levels("onboard")
    assert not imported & {"torch", "offline", "gymnasium", "matplotlib", "onnx"}, imported



@pytest.mark.parametrize("argv, spec", [
    (["evaluate", "pursuit", "--track", "-90,45"], "-90,45"),
    (["sil", "pursuit", "--track", "-90@6x20,45", "--start", "C"], "-90@6x20,45"),
    (["render", "-135@6x20,60@14", "--out", "frame.png"], "-135@6x20,60@14"),
    (["demo", "--track", "-90,-90,0,-90,-90,0"], "-90,-90,0,-90,-90,0"),
    (["track", "show", "-90,45"], "-90,45"),
])
def test_a_track_spec_starting_with_a_minus_is_read_as_a_value(argv, spec):
    args = build_parser(argv[0]).parse_args(argv)
    value = getattr(args, "spec", None) or args.track
    assert (value if isinstance(value, str) else value[0]) == spec
