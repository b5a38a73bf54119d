"""`clr3d --help`, `--version`, exit codes: the contract every subcommand follows."""

import json
import subprocess
import sys

import pytest

from clr3d_core import __version__
from clr3d_core.cli import main as cli


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"clr3d {__version__}"


def test_help_lists_every_subcommand_with_a_line():
    commands = cli.load_commands()
    text = cli.build_parser(commands).format_help()
    for cmd in commands:
        line = next((ln for ln in text.splitlines() if ln.strip().startswith(cmd.name + " ")), None)
        assert line is not None, f"{cmd.name} missing from clr3d --help"
        assert cmd.help.split()[0] in line


@pytest.mark.parametrize("name", [c.name for c in cli.load_commands()])
def test_every_subcommand_has_help(name, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main([name, "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert f"clr3d {name}" in out


def test_figure_commands_take_json():
    parser = cli.build_parser(cli.load_commands())
    for cmd in cli.load_commands():
        if cmd.json_output:
            sub = parser._subparsers._group_actions[0].choices[cmd.name]
            assert "--json" in sub.format_help()


def test_no_command_is_usage_error(capsys):
    assert cli.main([]) == 2


def test_unknown_command_exits_2():
    proc = subprocess.run([sys.executable, "-m", "clr3d_core.cli.main", "no-such-command"],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "invalid choice" in proc.stderr


def test_bad_input_exits_2_and_names_the_path(tmp_path, capsys):
    missing = tmp_path / "nowhere"
    assert cli.main(["info", str(missing), "--json"]) == 2
    err = capsys.readouterr().err
    assert str(missing) in err


def test_json_output_is_one_object_on_stdout(tmp_path, capsys, monkeypatch):
    # A throwaway command registered for this test: stdout must hold exactly the JSON result.
    from clr3d_core.cli.command import Command

    fake = Command("fake", "a test command", lambda p: None, lambda a: {"x": 1})
    monkeypatch.setattr(cli, "load_commands", lambda: [fake])
    assert cli.main(["fake", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == {"x": 1}


def test_unexpected_failure_exits_1(monkeypatch, capsys):
    from clr3d_core.cli.command import Command

    def boom(args):
        raise RuntimeError("disk on fire")

    fake = Command("fake", "a test command", lambda p: None, boom)
    monkeypatch.setattr(cli, "load_commands", lambda: [fake])
    assert cli.main(["fake"]) == 1
    assert "disk on fire" in capsys.readouterr().err
