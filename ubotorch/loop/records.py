"""Typed records and the one JSON-lines file format every log and run file uses.

A file is a sequence of JSON objects, one per line, each with a ``type``. Writers append one line
per record and flush it, so a process killed mid-write tears at most the last line; readers drop
a torn last line and, when asked to, cut it off the file so that appending continues cleanly.
A finished file may be kept xz-compressed beside its name (``run.jsonl.xz``); it reads the same.

Records read like the dicts they are written as (``record["y"]``) as well as by attribute.
"""
from __future__ import annotations

import dataclasses
import json
import lzma
import os
from pathlib import Path
from typing import Any, Callable, ClassVar, Dict, List, Optional, Union

import torch

__all__ = [
    "DoneRecord",
    "ErrorRecord",
    "EvaluationRecord",
    "JsonLines",
    "Record",
    "RobustnessRecord",
    "SpecRecord",
    "lean_evaluation",
    "parse_record",
    "write_atomically",
]

PathLike = Union[str, os.PathLike]


class Record:
    """Base of the typed records: a dataclass with a class-level ``type`` tag."""

    type: ClassVar[str]

    def __getitem__(self, key: str) -> Any:
        """Field ``key`` (records read like the JSON dicts they are written as)."""
        if key == "type":
            return self.type
        if key not in self.__dataclass_fields__:
            raise KeyError(key)
        return getattr(self, key)

    def __contains__(self, key: object) -> bool:
        return key == "type" or key in self.__dataclass_fields__

    def keys(self) -> List[str]:
        """The field names, ``type`` first (as in the JSON line)."""
        return list(self.to_dict())

    def get(self, key: str, default: Any = None) -> Any:
        """Field ``key``, or ``default`` when the record has no such field."""
        try:
            return self[key]
        except KeyError:
            return default

    def to_dict(self) -> Dict[str, Any]:
        """The JSON object written for this record, ``type`` first."""
        return {"type": self.type, **{f.name: getattr(self, f.name) for f in dataclasses.fields(self)}}


@dataclasses.dataclass
class EvaluationRecord(Record):
    """One told evaluation of the BO loop (a line of its log).

    Attributes:
        index: evaluation index (0-based, failures included).
        phase: "init" (Latin hypercube), "bo" (acquisition argmax) or "explore" (space-filling
            point while the data hold no information).
        x, x_unit: the point in user units and in the unit cube (d lists).
        y: its value, None for a failure.
        failed, error: whether the evaluation failed, and why.
        incumbent: the answer after this evaluation (user units), None before any success.
        incumbent_uo: the answer's unscented outcome (None before the first fit).
        best_observed: the best value so far.
        fit_seconds, acq_seconds: time spent fitting the GP after it and proposing it.
        lengthscales: m x d lengthscale samples after the fit (None before the first); not
            written where ``raw_lengthscales`` is, and read back as their exponential.
        raw_lengthscales: the chain's exact state (log-lengthscales), to resume bit for bit.
    """

    type: ClassVar[str] = "evaluation"
    index: int
    phase: str
    x: List[float]
    x_unit: List[float]
    y: Optional[float]
    failed: bool
    error: Optional[str]
    incumbent: Optional[List[float]]
    incumbent_uo: Optional[float]
    best_observed: Optional[float]
    fit_seconds: float
    acq_seconds: float
    lengthscales: Optional[List[List[float]]]
    raw_lengthscales: Optional[List[List[float]]]

    def to_dict(self) -> Dict[str, Any]:
        """The JSON object; ``lengthscales`` only where no ``raw_lengthscales`` determine them."""
        return lean_evaluation(super().to_dict())

    @classmethod
    def from_dict(cls, data: Dict[str, Any]) -> "EvaluationRecord":
        """The record of a JSON line, ``lengthscales = exp(raw_lengthscales)`` where not written."""
        fields = {k: v for k, v in data.items() if k != "type"}
        if "lengthscales" not in fields:
            raw = fields.get("raw_lengthscales")
            fields["lengthscales"] = None if raw is None else _exp(raw)
        return cls(**fields)


def lean_evaluation(data: Dict[str, Any]) -> Dict[str, Any]:
    """An evaluation line without the ``lengthscales`` its ``raw_lengthscales`` determine.

    The lengthscales are ``exp`` of the chain's state, so writing both doubled the loop logs;
    read back they agree with the fitted kernel's to the last bit or one ulp.
    """
    if data.get("raw_lengthscales") is not None and "lengthscales" in data:
        data = {k: v for k, v in data.items() if k != "lengthscales"}
    return data


def _exp(raw: List[List[float]]) -> List[List[float]]:
    # torch's exp, the kernel's own, so that reading a log gives the lengthscales it had
    return torch.tensor(raw, dtype=torch.float64).exp().tolist()


@dataclasses.dataclass
class SpecRecord(Record):
    """First line of a run file: the run's protocol (``RunSpec.to_dict()``)."""

    type: ClassVar[str] = "spec"
    spec: Dict[str, Any]


@dataclasses.dataclass
class RobustnessRecord(Record):
    """The incumbent's robustness after one BO iteration, on the true objective.

    Attributes:
        iteration: BO iteration (0: after the initial design).
        evaluations: evaluations made so far.
        incumbent: the point measured (user units).
        samples: Monte Carlo samples.
        mean, worst, std: the robustness figures (``ubotorch.evaluation.robustness``).
        seconds: the run's wall time when it was recorded.
        regret: J* - J(incumbent), the robust value's shortfall from the robust optimum, where
            the problem knows it (``Problem.robustness``); None otherwise, and then not written.
        metrics: the problem's further named figures of the incumbent (force-closure share, ...);
            None (not written) where it has none, and in files written before them.
    """

    type: ClassVar[str] = "robustness"
    iteration: int
    evaluations: int
    incumbent: List[float]
    samples: int
    mean: float
    worst: float
    std: float
    seconds: float = 0.0
    regret: Optional[float] = None
    metrics: Optional[Dict[str, float]] = None

    def to_dict(self) -> Dict[str, Any]:
        """The JSON object; ``regret`` and ``metrics`` only where known (earlier run files have no such keys)."""
        data = super().to_dict()
        for key in ("regret", "metrics"):
            if data[key] is None:
                del data[key]
        return data


@dataclasses.dataclass
class ErrorRecord(Record):
    """A failed attempt at a run (the next invocation resumes it)."""

    type: ClassVar[str] = "error"
    message: str
    traceback: str


@dataclasses.dataclass
class DoneRecord(Record):
    """Last line of a finished run file.

    Attributes:
        evaluations, failed: evaluations made, and how many failed.
        iterations: BO iterations.
        seconds: the run's wall time (all invocations).
        x_best: the final answer (user units).
        final: the last iteration's robustness ``{"mean", "worst", "std"}``, and its ``metrics`` where recorded.
    """

    type: ClassVar[str] = "done"
    evaluations: int
    failed: int
    iterations: int
    seconds: float
    x_best: List[float]
    final: Optional[Dict[str, float]]


_TYPES = {cls.type: cls for cls in (EvaluationRecord, SpecRecord, RobustnessRecord, ErrorRecord, DoneRecord)}


def parse_record(data: Dict[str, Any]) -> Union[Record, Dict[str, Any]]:
    """The typed record of a parsed JSON line; a line of another type (the config) stays a dict."""
    cls = _TYPES.get(data.get("type"))
    if cls is None:
        return data
    if cls is EvaluationRecord:
        return EvaluationRecord.from_dict(data)
    return cls(**{k: v for k, v in data.items() if k != "type"})


class JsonLines:
    """A JSON-lines file: append records one flushed line at a time, read them back.

    A finished file can be compacted to ``path + ".xz"`` (:meth:`compact`); reading takes the
    compressed twin where the plain file is missing, and appending to it first inflates it back
    to the plain file, so a compressed unfinished log resumes as a plain one would. Each step
    writes a temporary file and renames it, so a kill leaves the plain file, the compressed one or
    both with the same lines (the plain one is read first).

    Args:
        path: the file (created by the first append), named without the ``.xz``.
    """

    def __init__(self, path: PathLike) -> None:
        self.path = Path(path)
        self.compressed_path = self.path.with_name(self.path.name + COMPRESSED_SUFFIX)

    def existing_path(self) -> Path:
        """The file that holds the lines: the plain one, else the compressed twin, else the plain path."""
        if not self.path.exists() and self.compressed_path.exists():
            return self.compressed_path
        return self.path

    def exists(self) -> bool:
        """Whether the file holds at least one complete line."""
        return bool(self.read_raw())

    def append(self, record: Union[Record, Dict[str, Any]]) -> None:
        """Write ``record`` as one line and flush it (a kill can tear only this line)."""
        if self.existing_path() == self.compressed_path:
            self._inflate()
        data = record.to_dict() if isinstance(record, Record) else record
        with open(self.path, "a", encoding="utf-8") as handle:
            handle.write(json.dumps(data) + "\n")
            handle.flush()

    def read_raw(self, repair: bool = False) -> List[Dict[str, Any]]:
        """The parsed lines as dicts; a torn last line is ignored (and cut off if ``repair``).

        Args:
            repair: cut a torn last line off the file, so that appending continues cleanly.
        """
        source = self.existing_path()
        if not source.exists():
            return []
        data = source.read_bytes()
        if source == self.compressed_path:
            data = lzma.decompress(data)  # written whole and renamed into place: never torn
        complete = data[: data.rfind(b"\n") + 1]
        if repair and source == self.path and len(complete) != len(data):
            with open(self.path, "r+b") as handle:
                handle.truncate(len(complete))
        return [json.loads(line) for line in complete.decode("utf-8").splitlines() if line.strip()]

    def read(self, repair: bool = False) -> List[Union[Record, Dict[str, Any]]]:
        """The records, typed (see :func:`parse_record`); ``repair`` as :meth:`read_raw`."""
        return [parse_record(data) for data in self.read_raw(repair)]

    def compact(self) -> bool:
        """Replace the plain file by its xz-compressed twin (its complete lines); False if no plain file."""
        if not self.path.exists():
            return False
        data = self.path.read_bytes()
        write_atomically(self.compressed_path,
                         lzma.compress(data[: data.rfind(b"\n") + 1], preset=9 | lzma.PRESET_EXTREME))
        self.path.unlink()
        return True

    def _inflate(self) -> None:
        write_atomically(self.path, lzma.decompress(self.compressed_path.read_bytes()))
        self.compressed_path.unlink()


#: The suffix of a compacted JSON-lines file.
COMPRESSED_SUFFIX = ".xz"


def write_atomically(path: PathLike, data: Union[bytes, str, Callable[[Path], Any]]) -> None:
    """Replace ``path`` by ``data`` all at once: a kill leaves the old file or the new one, never half.

    The data go to a temporary file beside ``path`` (named for this process), which is renamed over it.

    Args:
        path: the file written.
        data: its bytes, its text (UTF-8), or a function that writes the temporary file it is given.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        if callable(data):
            data(tmp)
        else:
            tmp.write_bytes(data.encode("utf-8") if isinstance(data, str) else data)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
