"""The posture command: help lists the subcommands; errors are one line with an exit code."""
import subprocess
import sys


def run(*args):
    return subprocess.run([sys.executable, "-m", "posture", *args], capture_output=True, text=True)


def test_help_lists_subcommands():
    r = run("--help")
    assert r.returncode == 0
    assert "COMMAND" in r.stdout


def test_unknown_command_exits_nonzero():
    r = run("no-such-command")
    assert r.returncode != 0
    assert "invalid choice" in r.stderr
