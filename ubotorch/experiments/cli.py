"""Command line interface: ``ubotorch grasp``, ``ubotorch validate`` and ``ubotorch reproduce ...``.

Also runnable as ``python -m ubotorch.experiments.cli``.

Each command lives in its own module exposing ``configure_parser(parser)`` and ``main(args)``;
modules are imported only when their command runs, so ``ubotorch --help`` stays fast.
"""
from __future__ import annotations

import argparse
import importlib
import sys
from typing import Optional, Sequence

__all__ = ["UsageError", "build_parser", "main"]

class UsageError(ValueError):
    """Bad command-line input: printed as one line naming the option, exit status 2 (as argparse)."""


# command path -> (module, one-line help, keyword arguments of the module's configure_parser)
_COMMANDS = {
    ("grasp",): ("ubotorch.experiments.job.grasp_cli", "find a safe grasp for one object (the main job)", {}),
    ("validate",): ("ubotorch.experiments.validation.validate_cli",
                    "lift-and-shake trials of a grasp job's answer or of a reproduction's answers", {}),
    ("reproduce", "synthetic"): ("ubotorch.experiments.reproduce", "reproduce the RKHS / G-Mix results",
                                 {"study": "synthetic"}),
    ("reproduce", "grasp"): ("ubotorch.experiments.reproduce", "reproduce the paper's grasp experiments",
                             {"study": "grasp"}),
    ("reproduce", "ablation"): ("ubotorch.experiments.reproduce", "ablations of the departures from the paper",
                                {"study": "ablation"}),
    ("reproduce", "beyond"): ("ubotorch.experiments.reproduce",
                              "the grasp study beyond the paper: 6-D poses, objects from mesh files",
                              {"study": "beyond"}),
    ("reproduce", "physical"): ("ubotorch.experiments.reproduce", "UBO under the robot's physical pose noise",
                                {"study": "physical"}),
    ("reproduce", "hold"): ("ubotorch.experiments.reproduce",
                            "grasps that hold: BO against UBO on the hold margin, lifted and shaken under the pose noise",
                            {"study": "hold"}),
    ("reproduce", "hold-rule"): ("ubotorch.experiments.reproduce",
                                 "the hold study on the side-wrap placement rule with the guarded approach",
                                 {"study": "hold-rule"}),
    ("reproduce", "robust"): ("ubotorch.experiments.reproduce",
                              "robust BO compared: UBO's integration rules against BoTorch's risk-averse BO",
                              {"study": "robust"}),
    ("reproduce", "rule_accuracy"): ("ubotorch.experiments.studies.rule_accuracy",
                                     "the integration rules scored on the true functions, no GP", {}),
    ("reproduce", "report"): ("ubotorch.experiments.reporting.report", "aggregate a results folder: table, figures", {}),
    ("reproduce", "compress"): ("ubotorch.experiments.framework.compress", "compact a results folder's run files to xz", {}),
    ("reproduce", "readme"): ("ubotorch.experiments.reporting.study_pages",
                              "write each study's page, results/<study>/README.md, from its committed files", {}),
}


def build_parser() -> argparse.ArgumentParser:
    """Return the top-level parser with every sub-command attached (modules loaded lazily)."""
    parser = argparse.ArgumentParser(prog="ubotorch", description="Unscented Bayesian Optimization")
    commands = parser.add_subparsers(dest="command", required=True)
    groups = {}
    for path, (module_name, help_text, _) in _COMMANDS.items():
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
    module.configure_parser(full, **_COMMANDS[tuple(known._path)][2])
    args = full.parse_args(argv[len(known._path):])
    try:
        return int(module.main(args) or 0)
    except UsageError as error:
        full.error(str(error))  # prints usage and the message, exits 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
