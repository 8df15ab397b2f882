"""``ubotorch reproduce compress DIR``: compact a study folder's run files to xz, losslessly.

Every ``runs/*.jsonl`` (run files and loop logs, finished or not) and every lift-and-shake trial
file ``validation/*.jsonl`` becomes ``*.jsonl.xz`` (trial files byte for byte), the run files
lines in the format the current code writes (evaluation lines without the lengthscales their raw
state determines, :func:`ubotorch.loop.records.lean_evaluation`), and compacted files written before
that format are rewritten in it. Reports read both forms the same way and a compacted unfinished
run resumes (its files are inflated back on the first append), so a folder reports and continues
as before.
"""
from __future__ import annotations

import argparse
import json
import lzma
from pathlib import Path

from ubotorch.loop.records import JsonLines, lean_evaluation, write_atomically

__all__ = ["compress_folder", "configure_parser", "main"]


def compress_folder(out_dir: str) -> tuple:
    """Compact every JSON-lines file under ``out_dir/runs`` and ``out_dir/validation``; returns ``(files, bytes
    before, bytes after)``.

    ``bytes before`` counts the files as they were (plain or compressed); files already lean and
    compressed are left untouched and not counted.
    """
    runs = Path(out_dir) / "runs"
    files = before = after = 0
    for path in sorted(runs.glob("*.jsonl")):
        size = path.stat().st_size
        log = JsonLines(path)
        write_atomically(path, _lean_lines(path.read_bytes()))
        if log.compact():
            files, before, after = files + 1, before + size, after + log.compressed_path.stat().st_size
    for path in sorted(runs.glob("*.jsonl.xz")):
        size, data = path.stat().st_size, lzma.decompress(path.read_bytes())
        lean = _lean_lines(data)
        if lean != data:
            write_atomically(path, lzma.compress(lean, preset=9 | lzma.PRESET_EXTREME))
            files, before, after = files + 1, before + size, after + path.stat().st_size
    for path in sorted((Path(out_dir) / "validation").glob("*.jsonl")):  # trial files: kept as they are
        size, log = path.stat().st_size, JsonLines(path)
        if log.compact():
            files, before, after = files + 1, before + size, after + log.compressed_path.stat().st_size
    return files, before, after


def _lean_lines(data: bytes) -> bytes:
    """The complete lines of ``data`` with every evaluation line made lean; others byte for byte."""
    lines = data[: data.rfind(b"\n") + 1].splitlines(keepends=True)
    return b"".join(_lean_line(line) for line in lines)


def _lean_line(line: bytes) -> bytes:
    record = json.loads(line)
    if record.get("type") != "evaluation":
        return line
    lean = lean_evaluation(record)
    return line if lean is record else (json.dumps(lean) + "\n").encode("utf-8")


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Options of ``ubotorch reproduce compress``."""
    parser.add_argument("dir", help="experiment folder written by `ubotorch reproduce <study>`")


def main(args: argparse.Namespace) -> int:
    """Compact ``args.dir``'s run files; 1 if it has no ``runs`` folder."""
    if not (Path(args.dir) / "runs").is_dir():
        print(f"ubotorch reproduce compress: {args.dir}/runs is not a folder")
        return 1
    files, before, after = compress_folder(args.dir)
    print(f"{files} files compacted under {args.dir}: {before / 1e6:.1f} MB -> {after / 1e6:.1f} MB")
    return 0
