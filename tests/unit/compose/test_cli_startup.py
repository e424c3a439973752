"""``cosim``'s start-up: help without the heavy libraries, one parser per subcommand, Ctrl-C."""

from __future__ import annotations

import argparse
import importlib
import json
import subprocess
import sys

import pytest

import compose.cli.main as cli

HEAVY = ("scipy", "matplotlib", "filterpy", "mcap", "optuna", "compose.run.inprocess",
         "compose.study.sweep", "compose.study.summary")
PROBE = """
import json, sys
from compose.cli.main import main
try:
    main(sys.argv[1:])
except SystemExit:
    pass
print(json.dumps(sorted(m for m in sys.modules)))
"""


def modules_after(argv: list[str]) -> set[str]:
    """Modules loaded by ``cosim ARGV`` in a fresh interpreter (help exits via SystemExit)."""
    done = subprocess.run([sys.executable, "-c", PROBE, *argv], capture_output=True,
                          text=True, check=True)
    return set(json.loads(done.stdout.splitlines()[-1]))


def test_top_level_help_imports_no_subcommand() -> None:
    loaded = modules_after(["--help"])
    assert not [m for m in loaded if m.startswith("compose.cli.") and m != "compose.cli.main"]
    assert "zenoh" not in loaded
    assert "numpy" not in loaded


@pytest.mark.parametrize("command", sorted(cli.COMMANDS))
def test_subcommand_help_loads_only_its_module_and_nothing_heavy(command: str) -> None:
    loaded = modules_after([command, "--help"])
    assert cli.COMMANDS[command][0] in loaded
    others = {module for name, (module, _) in cli.COMMANDS.items()
              if module != cli.COMMANDS[command][0]}
    assert not loaded & others
    uses = {"record": {"mcap"}}.get(command, set())  # the recorder's own flags
    assert not [m for m in loaded if (m.split(".")[0] in HEAVY or m in HEAVY)
                and m.split(".")[0] not in uses]


def test_stub_help_lines_are_the_modules_own() -> None:
    """cosim --help shows the same line as the subcommand's own parser does."""
    full = cli.build_parser(full=True)
    sub = next(a for a in full._actions if isinstance(a, argparse._SubParsersAction))
    own = {choice.dest: choice.help for choice in sub._choices_actions}
    assert own == {name: help_line for name, (_, help_line) in cli.COMMANDS.items()}


def test_every_option_has_help() -> None:
    def walk(parser: argparse.ArgumentParser, where: str) -> list[str]:
        missing = []
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, child in action.choices.items():
                    missing += walk(child, f"{where} {name}")
            elif action.help is None:
                missing.append(f"{where} {action.option_strings or action.dest}")
        return missing

    assert walk(cli.build_parser(full=True), "cosim") == []


def test_percent_signs_print_once(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        cli.main(["sweep", "--help"])
    out = capsys.readouterr().out
    assert "95 %" in out
    assert "%%" not in out


@pytest.mark.parametrize(("argv", "expected"), [
    (["run", "x.toml"], "run"), (["--log-level", "DEBUG", "sweep"], "sweep"),
    (["--log-level=INFO", "demo"], "demo"), (["nope"], None), ([], None), (["-h"], None)])
def test_command_of(argv: list[str], expected: str | None) -> None:
    assert cli.command_of(argv) == expected


def test_unknown_command_is_argparse_error(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        cli.main(["nope"])
    assert exc.value.code == 2
    assert "invalid choice: 'nope'" in capsys.readouterr().err


def test_ctrl_c_while_the_subcommand_loads_is_one_line(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    def interrupted(name: str) -> object:
        raise KeyboardInterrupt

    monkeypatch.setattr(importlib, "import_module", interrupted)
    assert cli.main(["sweep", "x.toml"]) == 130
    assert capsys.readouterr().err == "cosim sweep: interrupted\n"


def test_ctrl_c_while_the_handler_imports_is_one_line(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    from compose.cli import scenarios as cmd_scenarios

    def interrupted(args: argparse.Namespace) -> int:
        raise KeyboardInterrupt

    monkeypatch.setattr(cmd_scenarios, "run", interrupted)
    assert cli.main(["scenarios"]) == 130
    assert capsys.readouterr().err == "cosim scenarios: interrupted\n"


def test_early_stop_status_is_the_exit_code() -> None:
    from protocol.errors import ExitCode

    assert cli.STOPPED_EARLY == ExitCode.STOPPED


@pytest.mark.parametrize("module", ["world_sim.process", "uav_observer.process",
                                    "ugv_planner.process", "compose.run.router"])
def test_process_help_loads_no_scipy_nor_filterpy(module: str) -> None:
    probe = (f"import json, sys\nfrom {module} import main\ntry:\n    main(['--help'])\n"
             "except SystemExit:\n    pass\nprint(json.dumps(sorted(sys.modules)))")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          check=True)
    loaded = set(json.loads(done.stdout.splitlines()[-1]))
    assert not {m.split(".")[0] for m in loaded} & {"scipy", "filterpy", "matplotlib"}
