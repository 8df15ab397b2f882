"""The main job's options, checked before anything heavy is imported or any file is written.

Cheap on purpose (no torch, no PyBullet): ``ubotorch grasp`` validates every option here first,
so a typo costs milliseconds, names the option, and leaves nothing behind.
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

from kinematics.noise_spec import parse_noise
from simulators.objects.catalog import APPROACHES, MESH_OBJECTS, OBJECT_NAMES

_NAMED = (*OBJECT_NAMES, *MESH_OBJECTS)

from ubotorch.experiments.studies.protocols import GRASP

__all__ = ["DEFAULT_OBJECT", "GRASP_METRICS", "JOB_KEYS", "NOISE_COVARIANCES", "PLACEMENTS", "GraspJobOptions"]

# Options that define a run: a resumed run must use the same ones (--iters may grow).
JOB_KEYS = ("object", "method", "dims", "facet", "thumb", "init", "input_noise", "metric", "seed", "noise")
#: How the loop uses a physical ``--noise``: its covariance at the facet centre, or per grasp.
NOISE_COVARIANCES = ("centre", "per-point")
#: Where the hand goes: the object's own placement, or the side-wrap rule read off its bounding box
#: (``simulators.objects.side_wrap_placement``).
PLACEMENTS = ("default", "side-wrap")
#: The main job's object. Not the paper's bottle: at the hand's 0.2 N m per finger joint no grasp
#: of the 592 g bottle resists its weight and the shake (margin 0.42, held in 0 of 10 trials),
#: while the 88 g bunny fits the hand and its answer holds.
DEFAULT_OBJECT = "bunny"
# The paper's budget and pose noise, the same for every object of the grasp study.
_DEFAULT = GRASP[OBJECT_NAMES[0]]
#: ``simulators.quality.METRICS``, spelled out: importing it would load SciPy before the options are checked.
GRASP_METRICS = ("simox", "ferrari-canny", "hold-margin")


@dataclasses.dataclass(frozen=True)
class GraspJobOptions:
    """One ``ubotorch grasp`` job (the CLI's options, same names).

    Attributes:
        object: a built-in object name or a mesh file.
        method: "ubo" (safe) or "bo" (``ubotorch.loop.config.PRESETS``).
        dims: pose parameters optimised, 2..6 (dx dy [dz rx ry rz]).
        placement: "default" (the object's placement) or "side-wrap" (the rule's, ``PLACEMENTS``).
        approach: "fixed" (the paper's: the hand closes where the parameters put it) or "contact"
            (from there a guarded move along the palm normal until the open hand touches the object;
            ``simulators.objects.catalog.APPROACHES``).
        facet, thumb: OBB facet 0..5 and thumb direction 0..3 (None: the placement's).
        init, iters: initial Latin-hypercube grasps and BO iterations after them.
        input_noise: sigma_x of the pose error, normalised units (used when ``noise`` is None).
        noise: a physical pose-noise model, ``joints:0.5deg`` or ``palm:2mm,1deg``
            (``kinematics.noise_spec``); None: the isotropic ``input_noise``, as in the paper.
        noise_covariance: with ``noise``, "centre" (the covariance at the facet centre for every
            candidate) or "per-point" (each candidate's own, from the arm's IK).
        metric: "hold-margin" (the default: how many times the lift and shake's loads the grasp
            resists), or the paper's "simox" or "ferrari-canny" (``GRASP_METRICS``).
        seed: seed of the run.
        out: output folder (None: ``out/grasp-<object>-<method>``).
        resume: continue the run in ``out``.
        robustness_samples: noisy grasps of the final robustness check.
        map_resolution: cells per side of the quality map (2-D only; 0: none).
        acquisition: a registry name replacing the method's acquisition (None: the preset's).
        plugins: modules or files to import first (they register acquisitions).
        quiet: no progress output.
        validate: lift-and-shake trials of the chosen grasp under the input noise at the end
            (``ubotorch.experiments.validation.validate``; 0: none).
    """

    object: str = DEFAULT_OBJECT
    method: str = "ubo"
    dims: int = 2
    placement: str = PLACEMENTS[0]
    approach: str = APPROACHES[0]
    facet: Optional[int] = None
    thumb: Optional[int] = None
    init: int = _DEFAULT.loop["n_init"]
    iters: int = _DEFAULT.n_iter
    input_noise: float = _DEFAULT.loop["input_noise_std"]
    metric: str = "hold-margin"
    seed: int = 0
    out: Optional[str] = None
    resume: bool = False
    robustness_samples: int = 100
    map_resolution: int = 30
    acquisition: Optional[str] = None
    plugins: Tuple[str, ...] = ()
    quiet: bool = False
    noise: Optional[str] = None
    noise_covariance: str = NOISE_COVARIANCES[0]
    validate: int = 50

    @property
    def label(self) -> str:
        """The object's name: built-in, or the mesh file's stem."""
        return self.object if self.object in _NAMED else Path(self.object).stem

    @property
    def out_dir(self) -> Path:
        """The output folder."""
        return Path(self.out or os.path.join("out", f"grasp-{self.label}-{self.method}"))

    def job(self) -> Dict[str, Any]:
        """The options that define the run (``job.json``; a resume must match them)."""
        data = {key: getattr(self, key) for key in JOB_KEYS}
        data["object"] = self.object if self.object in _NAMED else os.path.abspath(self.object)
        if self.noise is not None:
            data["noise_covariance"] = self.noise_covariance
        if self.placement != PLACEMENTS[0]:  # named only when not the default, as jobs before it had none
            data["placement"] = self.placement
        if self.approach != APPROACHES[0]:
            data["approach"] = self.approach
        return data

    def problems(self) -> List[str]:
        """One message per broken option (empty when all are fine); no file is touched."""
        rules = [
            ("--object", self._object_problem()),
            ("--method", None if self.method in ("ubo", "bo") else "must be 'ubo' or 'bo'"),
            ("--dims", None if 2 <= self.dims <= 6 else "must be in 2..6"),
            ("--placement", None if self.placement in PLACEMENTS else f"must be one of {', '.join(PLACEMENTS)}"),
            ("--approach", None if self.approach in APPROACHES else f"must be one of {', '.join(APPROACHES)}"),
            ("--facet", None if self.facet is None or 0 <= self.facet <= 5 else "must be in 0..5"),
            ("--thumb", None if self.thumb is None or 0 <= self.thumb <= 3 else "must be in 0..3"),
            ("--init", None if self.init >= 1 else "must be >= 1"),
            ("--iters", None if self.iters >= 0 else "must be >= 0"),
            ("--input-noise", None if math.isfinite(self.input_noise) and self.input_noise >= 0
             else "must be a finite number >= 0"),
            ("--noise", self._noise_problem()),
            ("--noise-covariance", None if self.noise_covariance in NOISE_COVARIANCES
             else f"must be one of {', '.join(NOISE_COVARIANCES)}"),
            ("--metric", None if self.metric in GRASP_METRICS else f"must be one of {', '.join(GRASP_METRICS)}"),
            ("--robustness-samples", None if self.robustness_samples >= 2 else "must be >= 2"),
            ("--map-resolution", None if self.map_resolution >= 0 else "must be >= 0"),
            ("--validate", None if self.validate >= 0 else "must be >= 0"),
            ("--out", self._out_problem()),
            ("--plugin", next((f"{p!r} does not exist" for p in self.plugins
                               if p.endswith(".py") and not os.path.isfile(p)), None)),
        ]
        return [f"{flag} {message}, got {self._given(flag)!r}" for flag, message in rules if message]

    def _given(self, flag: str) -> Any:
        name = flag[2:].replace("-", "_")
        return self.out_dir if name == "out" else (self.plugins if name == "plugin" else getattr(self, name))

    def _noise_problem(self) -> Optional[str]:
        if self.noise is None:
            return None
        try:
            parse_noise(self.noise)
        except ValueError as error:
            return str(error)
        return None

    def _object_problem(self) -> Optional[str]:
        if self.object in _NAMED:
            return None
        if not os.path.splitext(self.object)[1]:
            return f"must be one of {', '.join(_NAMED)} or a mesh file"
        return None if os.path.isfile(self.object) else "is not a built-in object and the file is not found"

    def _out_problem(self) -> Optional[str]:
        out = self.out_dir
        if out.exists() and not out.is_dir():
            return "is a file, not a folder"
        ancestor = out
        while not ancestor.exists():
            ancestor = ancestor.parent
        if not ancestor.is_dir() or not os.access(ancestor, os.W_OK | os.X_OK):
            return f"cannot be created ({ancestor} is not a writable folder)"
        history = out / "history.jsonl"
        if history.exists() and not self.resume:
            return f"already holds a run ({history}): use --resume to continue it, or another --out"
        job_path = out / "job.json"
        if self.resume and job_path.exists():
            try:
                previous = json.loads(job_path.read_text())
            except ValueError:
                return f"holds an unreadable {job_path}"
            job = self.job()
            changed = [f"--{k.replace('_', '-')} {previous.get(k)!r} -> {job.get(k)!r}"
                       for k in (*JOB_KEYS, "noise_covariance", "placement", "approach") if previous.get(k) != job.get(k)]
            if changed:
                return f"holds a run with other options, which --resume cannot change: {', '.join(changed)}"
        return None
