"""Report files that no command can shrink: atomic writes and the guard against fewer runs.

A report is computed in memory first; :func:`guard_summary` then compares the number of runs it
covers with the summary already in the folder and refuses (:class:`ReportRefused`) before any
file is written when the new one covers none or fewer. Every file is written to a temporary
name beside its target and renamed over it, so a killed report never leaves half a table.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Union

from ubotorch.loop.records import write_atomically

__all__ = ["ReportRefused", "guard_summary", "run_count", "write_figure", "write_json", "write_text"]

PathLike = Union[str, os.PathLike]


class ReportRefused(RuntimeError):
    """A report that would replace committed results with less; its message is one line."""


def run_count(summary: Any) -> int:
    """The number of runs a summary covers: the sum of every integer ``"runs"`` entry in it.

    Every study's summary counts its finished runs per method (and problem) under ``"runs"``.
    """
    if isinstance(summary, dict):
        own = summary.get("runs")
        total = own if isinstance(own, int) and not isinstance(own, bool) else 0
        return total + sum(run_count(v) for k, v in summary.items() if k != "runs")
    if isinstance(summary, list):
        return sum(run_count(v) for v in summary)
    return 0


def guard_summary(out_dir: PathLike, summary: Any, name: str = "summary.json") -> None:
    """Refuse a report whose summary covers no runs, or fewer than ``out_dir/name`` does.

    Args:
        out_dir: the experiment folder.
        summary: the new summary, not yet written.
        name: the summary file it would replace.

    Raises:
        ReportRefused: nothing to report, or fewer runs than the file it would replace.
    """
    out_dir = Path(out_dir)
    new = run_count(summary)
    if new == 0:
        raise ReportRefused(f"no finished runs under {out_dir}/runs: nothing written")
    path = out_dir / name
    if path.exists():
        try:
            old = run_count(json.loads(path.read_text()))
        except json.JSONDecodeError as error:
            raise ReportRefused(f"{path} is not valid JSON ({error}): nothing written") from None
        if new < old:
            raise ReportRefused(f"{path} covers {old} runs, {out_dir}/runs only {new}: nothing written "
                                f"(report into another folder, or finish the runs first)")


def write_text(path: PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    write_atomically(path, text)


def write_json(path: PathLike, data: Any) -> None:
    """Write ``data`` as indented JSON (and a final newline) to ``path`` atomically."""
    write_text(path, json.dumps(data, indent=2) + "\n")


def write_figure(figure, path: PathLike, **savefig_kwargs: Any) -> None:
    """Save a matplotlib figure to ``path`` atomically (its format taken from ``path``'s suffix)."""
    fmt = Path(path).suffix.lstrip(".") or None
    write_atomically(path, lambda tmp: figure.savefig(tmp, format=fmt, **savefig_kwargs))
