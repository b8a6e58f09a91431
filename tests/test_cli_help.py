"""Every option of every command says what it does (``visuotactile COMMAND --help``)."""
import argparse

from visuotactile.cli import build_parser


def _options(parser, prefix="visuotactile"):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _options(sub, f"{prefix} {name}")
        elif not isinstance(action, argparse._HelpAction):
            yield prefix, action


def test_every_option_has_help_text():
    missing = [f"{cmd} {a.option_strings or a.dest}" for cmd, a in _options(build_parser())
               if not a.help]
    assert missing == []


def test_python_dash_m_runs_the_same_command_line():
    import subprocess
    import sys
    out = subprocess.run([sys.executable, "-m", "visuotactile", "dataset", "info", "--help"],
                         capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.startswith("usage: visuotactile dataset info")
    bad = subprocess.run([sys.executable, "-m", "visuotactile", "dataset", "info", "/nonexistent.h5"],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "visuotactile dataset info: error:" in bad.stderr
