"""newt-cosim imports only the module of the subcommand named on the command line: the
table of subcommands per module must be what the modules register."""

import argparse

import pytest

from newt_cosim.cli import SUBCOMMAND_MODULES, build_parser


def registered(parser):
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return list(action.choices)


def test_table_is_what_the_modules_register():
    every = registered(build_parser([]))
    assert every == [n for names in SUBCOMMAND_MODULES.values() for n in names]
    for names in SUBCOMMAND_MODULES.values():
        for name in names:
            assert registered(build_parser([name, "--help"])) == list(names)


@pytest.mark.parametrize("argv", [["--help"], ["-h", "run"], ["no-such-command"], None])
def test_help_and_unknown_commands_list_every_subcommand(argv):
    every = [n for names in SUBCOMMAND_MODULES.values() for n in names]
    assert registered(build_parser(argv)) == every
