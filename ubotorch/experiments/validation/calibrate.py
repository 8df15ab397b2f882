"""Cross-check of the lift-and-shake trial between two physics engines (``ubotorch validate calibrate``).

Per object, ``grasps`` static grasps are chosen across the static-quality range: ``4 x grasps``
uniform parameter draws (seeded) are grasped statically, the approach collisions dropped, and the
grasps at evenly spaced quality ranks kept. Each runs the same lift-and-shake protocol in PyBullet
and in MuJoCo (``simulators.dynamic.engines``). The summary gives, overall, per class (light: glass, mug,
bunny, carton; heavy: bottle, drill) and per object, the agreement of held / dropped, the
counts of each disagreement, and Spearman's rank correlation of the two engines' slips. The
JSON file is rewritten (atomically) after every object; a rerun keeps every object it holds and
refuses a file of other settings (it never replaces a cross-check with a smaller one).
"""
from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence

import numpy as np

from ubotorch.loop.records import write_atomically

__all__ = ["CLASSES", "calibrate", "choose_grasps", "engine_agreement"]

#: Object classes of the cross-check.
CLASSES: Dict[str, Sequence[str]] = {"light": ("glass", "mug", "bunny", "carton"), "heavy": ("bottle", "drill")}
ENGINE_PAIR = ("pybullet", "mujoco")


def choose_grasps(simulator, count: int, seed: int) -> List[Any]:
    """``count`` static grasps of ``simulator`` at evenly spaced ranks of quality (module docstring)."""
    rng = np.random.default_rng(seed)
    results = [simulator.grasp(params) for params in rng.uniform(size=(4 * count, simulator.dims))]
    results = sorted((r for r in results if not r.collided_at_approach), key=lambda r: r.quality)
    if not results:
        return []
    ranks = np.unique(np.linspace(0, len(results) - 1, min(count, len(results))).round().astype(int))
    return [results[i] for i in ranks]


def engine_agreement(records: Sequence[Dict[str, Any]]) -> Dict[str, Any]:
    """Agreement of held / dropped between the two engines, the disagreements and the slips' rank correlation."""
    from scipy import stats

    both = [r for r in records if all(r[e]["error"] is None for e in ENGINE_PAIR)]
    if not both:
        return {"grasps": 0, "agreement": None, "rank_correlation": None}
    held = {e: np.array([r[e]["held"] for r in both], dtype=bool) for e in ENGINE_PAIR}
    first, second = (held[e] for e in ENGINE_PAIR)
    slips = [np.array([r[e]["displacement"] for r in both], dtype=float) for e in ENGINE_PAIR]
    finite = np.isfinite(slips[0]) & np.isfinite(slips[1])
    rho = None
    if finite.sum() >= 3 and np.ptp(slips[0][finite]) > 0 and np.ptp(slips[1][finite]) > 0:
        rho = float(stats.spearmanr(slips[0][finite], slips[1][finite]).statistic)
    return {"grasps": len(both), "agreement": float(np.mean(first == second)),
            "held": {e: int(held[e].sum()) for e in ENGINE_PAIR}, "both_held": int((first & second).sum()),
            "both_dropped": int((~first & ~second).sum()), f"{ENGINE_PAIR[0]}_only": int((first & ~second).sum()),
            f"{ENGINE_PAIR[1]}_only": int((~first & second).sum()), "rank_correlation": rho,
            "rank_correlation_method": "Spearman's rho of the two engines' slips (m)",
            "unsimulated": len(records) - len(both)}


def _write(path: Path, summary: Dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomically(path, json.dumps(summary, indent=1) + "\n")


def _summary(records: List[Dict[str, Any]], settings: Dict[str, Any]) -> Dict[str, Any]:
    seconds = {e: [r[e]["seconds"] for r in records if r[e]["error"] is None] for e in ENGINE_PAIR}
    return {"engines": list(ENGINE_PAIR), **settings, **engine_agreement(records),
            "classes": {name: {"objects": list(objects), **engine_agreement([r for r in records if r["object"] in objects])}
                        for name, objects in CLASSES.items()},
            "objects": {name: engine_agreement([r for r in records if r["object"] == name])
                        for name in dict.fromkeys(r["object"] for r in records)},
            "seconds_per_trial": {e: float(np.mean(s)) if s else None for e, s in seconds.items()},
            "grasps": records}


def calibrate(out: os.PathLike, grasps: int = 60, objects: Optional[Sequence[str]] = None, seed: int = 0,
              protocol=None, cache_dir: Optional[os.PathLike] = None,
              progress: Optional[Callable[[str, int], Callable[[], None]]] = None) -> Dict[str, Any]:
    """Run the cross-check and write it to ``out`` (JSON); the summary (module docstring).

    Args:
        out: the JSON file.
        grasps: grasps per object.
        objects: object names (``None``: every object of ``CLASSES``).
        seed: seeds each object's parameter draws (with the object's name).
        protocol: the ``LiftAndShake`` protocol (``None``: the defaults).
        cache_dir: the V-HACD cache.
        progress: ``(description, total) -> tick``.

    Raises:
        ValueError: an unknown object, MuJoCo not installed, or an ``out`` that holds a cross-check of
            other settings (grasps per object, seed, protocol) or no readable one; nothing is run then.
    """
    from simulators import LiftAndShake, PyBulletGraspSimulator, make_validator

    from ubotorch.loop.seeding import derive_seed

    protocol = LiftAndShake() if protocol is None else protocol
    objects = list(objects) if objects else [name for names in CLASSES.values() for name in names]
    unknown = [name for name in objects if all(name not in names for names in CLASSES.values())]
    if unknown:
        raise ValueError(f"objects must be among {', '.join(n for ns in CLASSES.values() for n in ns)}, got {unknown}")
    out = Path(out)
    settings = {"grasps_per_object": int(grasps), "seed": int(seed), "protocol": protocol.to_dict(),
                "selection": "4 x grasps uniform draws per object, approach collisions dropped, evenly spaced "
                             "static-quality ranks kept"}
    records: List[Dict[str, Any]] = []
    if out.exists():  # continue it, every object kept; never overwrite a cross-check of other settings
        try:
            previous = json.loads(out.read_text())
        except ValueError:
            raise ValueError(f"--out {out} is not a readable cross-check: remove it or write elsewhere") from None
        changed = [k for k, v in settings.items() if previous.get(k) != v]
        if changed:
            raise ValueError(f"--out {out} holds a cross-check of other settings ({', '.join(changed)}): remove it "
                             "or write elsewhere")
        records = list(previous.get("grasps", []))
    done = {name for name in objects if sum(r["object"] == name for r in records) > 0}
    tick = (progress or (lambda description, total: lambda: None))("engine cross-check",
                                                                   grasps * len(set(objects) - done))
    for name in objects:
        if name in done:
            continue
        simulator = PyBulletGraspSimulator(name)
        validators = {engine: make_validator(engine, simulator, protocol, cache_dir) for engine in ENGINE_PAIR}
        try:
            for index, result in enumerate(choose_grasps(simulator, grasps, derive_seed("calibrate", name, seed))):
                record = {"object": name, "index": index, "params": [float(v) for v in result.params],
                          "quality": float(result.quality), "force_closure": bool(result.force_closure)}
                for engine, validator in validators.items():
                    started = time.perf_counter()
                    outcome = validator.simulate(result)
                    record[engine] = {**outcome.to_dict(), "seconds": time.perf_counter() - started}
                records.append(record)
                tick()
        finally:
            for validator in validators.values():
                validator.close()
            simulator.close()
        _write(out, _summary(records, settings))
    summary = _summary(records, settings)
    _write(out, summary)
    return summary
