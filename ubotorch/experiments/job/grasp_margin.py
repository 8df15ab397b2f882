"""The main job's hold margin of a grasp: how many times the lift-and-shake loads it resists.

Whatever metric the job optimises, its answer and its best observation are re-grasped once at
their nominal pose and scored with ``simulators.quality.hold_margin`` on the contacts of that closing,
so ``result.json`` says whether the answer can hold (α ≥ 1) and what limits it.
"""
from __future__ import annotations

import math
from typing import Any, Dict, List, Optional

__all__ = ["cannot_hold_line", "dropped_line", "hold_record", "margin_line"]


def _scorer(objective) -> Any:
    """The objective's ``HoldMarginScorer``: the simulator's own for a hold-margin job, else one
    built once and kept on the objective (its mass and Jacobians do not change)."""
    simulator = objective.simulator
    own = getattr(simulator, "_hold", None)
    if own is not None:
        return own
    if getattr(objective, "_hold_scorer", None) is None:
        from simulators.quality.hold_margin import HoldMarginScorer

        objective._hold_scorer = HoldMarginScorer(simulator.hand, simulator.mesh)
    return objective._hold_scorer


def hold_record(objective, x: List[float]) -> Dict[str, Any]:
    """The hold margin of the grasp at ``x`` (``result.json``'s ``hold_margin``).

    Returns:
        alpha, binding_load, binding_joint, capped, contacts, mass_kg, joint_torque_Nm, friction,
        torsional_friction_m, and "holds" (alpha >= 1); ``{"error": message}`` when the object's
        mesh has no volume (no mass) or the grasp cannot be simulated.
    """
    from simulators.quality.hold_margin import object_mass

    try:
        scorer = _scorer(objective)
        result = objective.grasp(x)
    except Exception as error:  # noqa: BLE001 - the job's other results stand without the margin
        return {"error": f"{type(error).__name__}: {error}"}
    settings = scorer.settings
    contacts = result.contacts
    if result.collided_at_approach or len(contacts) < 2:
        hold = None
    elif result.hold is not None:
        hold = result.hold
    else:
        hold = scorer.score(result, objective.simulator.link_pose(result.hand_pose)).hold
    record = {"alpha": 0.0, "binding_load": None, "binding_joint": None, "capped": False} if hold is None \
        else hold.to_dict()
    record.pop("status", None)
    record.update(holds=record["alpha"] >= 1.0, contacts=len(contacts),
                  mass_kg=object_mass(scorer.mesh, settings.density)[0], joint_torque_Nm=settings.joint_torque,
                  friction=settings.friction, torsional_friction_m=settings.torsional_friction)
    return record


def margin_line(record: Optional[Dict[str, Any]]) -> str:
    """One table cell: ``α = 1.37 (shake +z, l_hand_thumb_distal_joint)``."""
    if record is None:
        return "n/a"
    if "error" in record:
        return "not computed"
    alpha = record["alpha"]
    if record["capped"]:
        return f">= {alpha:.3g} (the palm carries it)"
    if alpha == 0.0 or not math.isfinite(alpha):
        return "0 (friction cannot resist " + (record["binding_load"] or "a load") + ")"
    joint = (record["binding_joint"] or "").replace("l_hand_", "").replace("_joint", "")
    return f"{alpha:.3g} ({record['binding_load']}, {joint})"


def cannot_hold_line(record: Optional[Dict[str, Any]], label: str, best_tried: Optional[Dict[str, Any]] = None,
                     tried: int = 0, validation: Optional[Dict[str, Any]] = None) -> Optional[str]:
    """The one line printed before the tables when the answer's margin is below 1 (else None).

    When the answer's lift-and-shake trials mostly held, the line says so instead: the margin is
    then a conservative bound (the trials decide, as in ``dropped_line``).

    Args:
        record: the answer's ``hold_record``.
        label: the object's name.
        best_tried: in a job that optimised the hold margin, the ``hold_record`` of its best
            observation, the largest margin of every grasp it tried (None otherwise); below 1, the
            line says that no grasp tried can hold the object, rather than only the answer.
        tried: how many grasps the job tried.
        validation: the job's ``validation`` (``success_rate``, ``held``, ``trials``), or None.
    """
    if not record or "error" in record or record["alpha"] >= 1.0:
        return None
    grams, torque = 1000 * record["mass_kg"], record["joint_torque_Nm"]
    if validation and "error" not in validation and validation["success_rate"] >= 0.5:
        return (f"The answer's hold margin, {margin_line(record)}, is below 1 at {torque:g} N m per joint, yet it "
                f"held the {grams:.0f} g {label} in {validation['held']} of {validation['trials']} noisy lift-and-shake "
                "trials: here the margin is a conservative bound.")
    if best_tried and "error" not in best_tried and best_tried["alpha"] < 1.0:
        return (f"No grasp of this hand can hold the {grams:.0f} g {label} here: the best of the {tried} grasps tried "
                f"has a hold margin of {margin_line(best_tried)}, below 1 at {torque:g} N m per joint; the answer "
                "below is the most robust grasp, not a safe one.")
    return (f"The answer cannot hold the {grams:.0f} g {label} when lifted and shaken: its hold "
            f"margin is {margin_line(record)}, below 1 at {torque:g} N m per joint.")


def dropped_line(validation: Optional[Dict[str, Any]], record: Optional[Dict[str, Any]], label: str) -> Optional[str]:
    """The one line printed before the tables when most of the answer's lift-and-shake trials dropped it (else None).

    The static margin can call a grasp firm that the lift tips out of the hand (a pinch of an edge),
    so the trials' verdict is said first whatever the margin.

    Args:
        validation: the job's ``validation`` (``success_rate``, ``held``, ``trials``, ``ci95``), or None.
        record: the answer's ``hold_record`` (None: the job's metric was not the hold margin).
        label: the object's name.
    """
    if not validation or "error" in validation or validation["success_rate"] >= 0.5:
        return None
    low, high = validation["ci95"]
    margin = (f", although its hold margin is {margin_line(record)}"
              if record and "error" not in record and record["alpha"] >= 1.0 else "")
    return (f"The answer does not hold the {label} when lifted and shaken: {validation['held']} of "
            f"{validation['trials']} noisy trials held ({100 * low:.0f}-{100 * high:.0f} %, Wilson 95 %){margin}.")
