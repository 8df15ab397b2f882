"""Picture strips of the grasps on which the two engines disagree (``ubotorch validate strips``).

From an engine cross-check (``calibrate``'s JSON file), ``count`` grasps where PyBullet and MuJoCo
give different verdicts are chosen, alternating between the two kinds of disagreement and across
the objects (in the file's order), and each trial is simulated again in both engines with
pictures at the same times from the same camera (``simulators.dynamic.render``). Each strip,
``disagreements/<object>-<index>.png``, shows PyBullet's pictures above MuJoCo's, each row titled
with its verdict; ``disagreements.json`` lists the strips with the verdicts of the re-run and of
the file, so that a reader sees that the pictures are of the trials counted.
"""
from __future__ import annotations

import itertools
import json
import os
from pathlib import Path
from typing import Any, Dict, List, Sequence

from ubotorch.loop.records import write_atomically

__all__ = ["choose_disagreements", "disagreement_strips"]

ENGINES = ("pybullet", "mujoco")


def choose_disagreements(records: Sequence[Dict[str, Any]], count: int) -> List[Dict[str, Any]]:
    """Up to ``count`` records whose engines disagree: PyBullet-only and MuJoCo-only holds in turn, objects in turn."""
    kinds: Dict[str, Dict[str, List[Dict[str, Any]]]] = {engine: {} for engine in ENGINES}
    for record in records:
        verdicts = [record[engine] for engine in ENGINES]
        if any(v["error"] is not None for v in verdicts) or verdicts[0]["held"] == verdicts[1]["held"]:
            continue
        holder = ENGINES[0] if verdicts[0]["held"] else ENGINES[1]
        kinds[holder].setdefault(record["object"], []).append(record)
    # Per kind, one grasp per object in turn; then the two kinds in turn.
    queues = [[r for round_ in itertools.zip_longest(*by_object.values()) for r in round_ if r is not None]
              for by_object in kinds.values()]
    merged = [r for pair in itertools.zip_longest(*queues) for r in pair if r is not None]
    return merged[:count]


def _row_title(engine: str, outcome, threshold: float) -> str:
    from simulators.dynamic.render import verdict

    return f"{engine}: {verdict(outcome, threshold)}"


def disagreement_strips(calibration: os.PathLike, count: int = 6, size: int = 240, progress=None) -> Dict[str, Any]:
    """Draw the strips of ``count`` disagreements of the cross-check file ``calibration`` (module docstring).

    Args:
        calibration: the JSON file ``ubotorch validate calibrate`` wrote.
        count: strips to draw.
        size: picture side in pixels.
        progress: ``(description, total) -> tick``, or None.

    Returns:
        ``disagreements.json``'s content: ``{"source", "protocol", "strips": [{"object", "index",
        "params", "file", "pybullet": {"held", "displacement", "rotation"}, "mujoco": {...},
        "recorded": {engine: held}}]}``.

    Raises:
        ValueError: the file holds no grasps, or no disagreement.
    """
    import numpy as np

    from simulators import LiftAndShake, PyBulletGraspSimulator, make_validator
    from simulators.dynamic.render import lift_and_shake_camera, save_strip

    path = Path(calibration)
    data = json.loads(path.read_text())
    chosen = choose_disagreements(data.get("grasps", []), count)
    if not chosen:
        raise ValueError(f"{path} holds no grasp on which the engines disagree")
    import dataclasses

    fields = {field.name for field in dataclasses.fields(LiftAndShake)}  # to_dict adds derived figures
    protocol = LiftAndShake(**{k: tuple(v) if isinstance(v, list) else v for k, v in data["protocol"].items()
                               if k in fields})
    if protocol.to_dict() != data["protocol"]:
        raise ValueError(f"{path}'s protocol is not one this version's LiftAndShake reproduces")
    folder = path.parent / "disagreements"
    folder.mkdir(parents=True, exist_ok=True)
    tick = (progress or (lambda description, total: lambda: None))("strips", len(chosen))
    strips, simulators = [], {}
    for record in chosen:
        name = record["object"]
        if name not in simulators:
            simulators[name] = PyBulletGraspSimulator(name)
        simulator = simulators[name]
        result = simulator.grasp(np.asarray(record["params"], dtype=np.float64))
        frames, titles, entry = [], [], {"object": name, "index": record["index"], "params": record["params"]}
        camera = lift_and_shake_camera(result, simulator, protocol)  # one camera: the same view in both engines
        for engine in ENGINES:
            validator = make_validator(engine, simulator, protocol)
            try:
                outcome = validator.simulate(result, frames=8, camera=camera, size=size)
                frames += validator.frames
                titles.append(_row_title(engine, outcome, protocol.threshold))
                entry[engine] = {"held": outcome.held, "displacement": outcome.displacement,
                                 "rotation": outcome.rotation, "in_contact": outcome.in_contact}
            finally:
                validator.close()
        entry["recorded"] = {engine: record[engine]["held"] for engine in ENGINES}
        entry["file"] = f"disagreements/{name}-{record['index']:03d}.png"
        save_strip(frames, path.parent / entry["file"], f"{name}, grasp {record['index']}: PyBullet's pictures, then "
                   f"MuJoCo's\n" + "\n".join(titles))
        strips.append(entry)
        tick()
    for simulator in simulators.values():
        simulator.close()
    summary = {"source": path.name, "protocol": data["protocol"], "strips": strips}
    write_atomically(path.parent / "disagreements.json", json.dumps(summary, indent=2) + "\n")
    return summary
