"""Command line interface: ``ubotorch grasp`` and ``ubotorch reproduce {synthetic,grasp,report}``.

Each command lives in its own module exposing ``configure_parser(parser)`` and ``main(args)``;
modules are imported only when their command runs, so ``ubotorch --help`` stays fast.
"""
from __future__ import annotations

import argparse
import importlib
import sys
from typing import Optional, Sequence

# command path -> (module, one-line help)
_COMMANDS = {
    ("grasp",): ("ubotorch.experiments.grasp_job", "find a safe grasp for one object (the main job)"),
    ("reproduce", "synthetic"): ("ubotorch.experiments.synthetic", "reproduce the RKHS / G-Mix results"),
    ("reproduce", "grasp"): ("ubotorch.experiments.grasp", "reproduce the paper's grasp experiments"),
    ("reproduce", "report"): ("ubotorch.experiments.report", "aggregate a results folder: table, figures"),
}


def build_parser() -> argparse.ArgumentParser:
    """Return the top-level parser with every sub-command attached (modules loaded lazily)."""
    parser = argparse.ArgumentParser(prog="ubotorch", description="Unscented Bayesian Optimization")
    commands = parser.add_subparsers(dest="command", required=True)
    groups = {}
    for path, (module_name, help_text) in _COMMANDS.items():
        if len(path) == 1:
            sub = commands.add_parser(path[0], help=help_text, add_help=False)
        else:
            if path[0] not in groups:
                group_parser = commands.add_parser(path[0], help=f"{path[0]} commands")
                groups[path[0]] = group_parser.add_subparsers(dest="subcommand", required=True)
            sub = groups[path[0]].add_parser(path[1], help=help_text, add_help=False)
        # add_help=False: "--help" after a command reaches the command's own full parser.
        sub.set_defaults(_module=module_name, _path=path, _help=help_text)
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of the ``ubotorch`` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    # Parse once to find the command, then let its module add its own options and parse again.
    known, _ = parser.parse_known_args(argv)
    module = importlib.import_module(known._module)
    full = argparse.ArgumentParser(prog="ubotorch " + " ".join(known._path), description=known._help)
    module.configure_parser(full)
    args = full.parse_args(argv[len(known._path):])
    return int(module.main(args) or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
