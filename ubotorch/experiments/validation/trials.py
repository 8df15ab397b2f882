"""The trials of one answer: their draws, their file, and the resume of a validation grown from N to M.

Trial ``i`` of answer ``x`` grasps at ``x + σ ε_i`` (``ubotorch.evaluation.perturb``, one draw per
trial seeded by (seed, i)) or at a ``perturbation``'s draw (``physical_trials.PhysicalTrials``) and
runs the lift and shake; the records are appended to a JSON-lines file as they finish, after a
``validation`` header that a rerun must match (``ubotorch.experiments.validation.validate``).
"""
from __future__ import annotations

import json
import os
from typing import Any, Callable, Dict, List, Optional, Sequence, Union

import torch

from ubotorch.evaluation import perturb
from ubotorch.loop.records import JsonLines
from ubotorch.loop.seeding import derive_seed

__all__ = ["ValidationInputError", "noise_record", "run_trials", "trial_params"]

PathLike = Union[str, os.PathLike]
Tick = Optional[Callable[[], None]]


class ValidationInputError(ValueError):
    """An input the validation cannot use (a result file, a run folder, a trial file of another validation)."""


def _header(x: Sequence[float], noise: float, seed: int, protocol, engine: str = "pybullet",
            boundary: str = "reset") -> Dict[str, Any]:
    # Through JSON once, so that it compares equal to what a file gives back; the default
    # engine and boundary are not named, so that the files written before there were others still match.
    extra = {**({} if engine == "pybullet" else {"engine": engine}),
             **({} if boundary == "reset" else {"boundary": boundary})}
    return json.loads(json.dumps({"type": "validation", "x": [float(v) for v in x], "noise": noise_record(noise),
                                  "seed": int(seed), "protocol": protocol.to_dict(), **extra}))


def noise_record(noise: Union[float, str]) -> Union[float, str]:
    """What a trial file and a summary record as the noise: sigma_x, or the words of a perturbation's own noise."""
    return noise if isinstance(noise, str) else float(noise)


def trial_params(x: Sequence[float], noise: float, seed: int, index: int, boundary: str = "reset") -> torch.Tensor:
    """The parameters of trial ``index``: ``perturb(x, noise, 1, derive_seed("validate", seed, index), boundary)``.

    ``boundary`` is the run's boundary model (``ubotorch.boundary``): "reset", the paper's, puts a
    coordinate that leaves [0, 1] back; "extend" grasps where the noise lands, beyond the box.
    """
    return perturb(torch.tensor(list(x), dtype=torch.float64), float(noise), 1, derive_seed("validate", seed, index),
                   boundary=boundary)[0]


def run_trials(validator, x: Sequence[float], noise: float, trials: int, seed: int, path: Optional[PathLike] = None,
               tick: Tick = None, restart: bool = False, perturbation: Optional[Callable] = None,
               boundary: str = "reset") -> List[Dict[str, Any]]:
    """The first ``trials`` trial records of answer ``x``; those already in ``path`` are not rerun.

    Args:
        validator: a ``simulators.dynamic.validator.DynamicGraspValidator``.
        x: the answer (normalised parameters).
        noise: σ of the input noise (normalised units).
        trials: N.
        seed: seed of the perturbations.
        path: the JSON-lines file (``None``: nothing is written).
        tick: called after each trial (and once per trial found in the file).
        restart: a file of another validation is replaced instead of refused.
        perturbation: ``(validator, x, seed, index) -> (fields, DynamicOutcome)``, trial ``index``
            drawn from another noise (``noise`` then names it); None: :func:`trial_params`.
        boundary: the boundary model of :func:`trial_params` (the file's header names one other than "reset").

    Returns:
        ``trials`` dicts: ``index``, ``params`` (or the perturbation's fields) and the ``DynamicOutcome`` fields.

    Raises:
        ValidationInputError: ``path`` holds another validation (and not ``restart``); nothing is written then.
    """
    header = _header(x, noise, seed, validator.protocol, getattr(validator, "engine", "pybullet"), boundary)
    log = JsonLines(path) if path is not None else None
    done: List[Dict[str, Any]] = []
    if log is not None:
        lines = log.read_raw(repair=True)
        if lines and lines[0] != header:
            if not restart:
                changed = [key for key in header if lines[0].get(key) != header[key]]
                raise ValidationInputError(f"{path} holds another validation (its {', '.join(changed) or 'header'} "
                                           f"differ): remove it or write elsewhere")
            lines = []
            log.path.unlink()
        done = [line for line in lines[1:] if line.get("type") == "trial"][:trials]
        if not lines:
            log.path.parent.mkdir(parents=True, exist_ok=True)
            log.append(header)
    for _ in done:
        if tick is not None:
            tick()
    for index in range(len(done), trials):
        if perturbation is None:
            params = trial_params(x, noise, seed, index, boundary)
            fields, outcome = {"params": params.tolist()}, validator.trial(params)
        else:
            fields, outcome = perturbation(validator, x, seed, index)
        record = {"type": "trial", "index": index, **fields, **outcome.to_dict()}
        if log is not None:
            log.append(record)
        done.append(record)
        if tick is not None:
            tick()
    return done
