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
