"""The lift-and-shake protocol's constants and the hand's motion after the fingers have closed.

The object rests on a table under gravity from the first step (never welded, never released);
the fingers close with a torque- and speed-limited motor towards full closure until they stop on
the object (or at their limits); from that moment, time ``s = 0``, the hand

1. *rests* ``rest_time`` with the object still on the table (the grip settles),
2. *lifts* ``lift_height`` in ``lift_time``, ``z(s) = h/2 (1 − cos πs/T)``,
3. *shakes* along each axis of ``shake_axes`` in turn, ``shake_cycles`` periods of
   ``d(s) = A (1 − cos 2πfs)`` (peak to peak ``2A``, peak acceleration ``A (2πf)²``),
4. *holds* still ``hold_time``.

``docs/lift_and_shake.md`` says which published protocols these constants follow and why.
"""

from __future__ import annotations

import dataclasses
import math
from fractions import Fraction
from typing import Any, Dict, Tuple

import numpy as np

__all__ = ["ABORT_FACTOR", "AXES", "CHECK_INTERVAL", "LIFT_FORCE_WINDOW", "LiftAndShake", "STOP_INTERVAL",
           "parse_override"]

#: The world axes a shake may follow.
AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}
#: A trial stops early once the object is this many thresholds away (it has fallen out), checked
#: every CHECK_INTERVAL seconds; the fingers' speeds are checked every STOP_INTERVAL while closing;
#: the lift-off force is averaged over LIFT_FORCE_WINDOW after the table lets the object go.
ABORT_FACTOR, CHECK_INTERVAL, STOP_INTERVAL, LIFT_FORCE_WINDOW = 5.0, 0.1, 0.025, 0.1
_MAY_BE_ZERO = ("backoff", "rest_time", "hold_time", "spinning_friction", "rolling_friction", "armature")
_INTEGERS = ("shake_cycles", "solver_iterations")


@dataclasses.dataclass(frozen=True)
class LiftAndShake:
    """The lift-and-shake protocol (units: kg, m, s, N, rad); the module docstring gives its phases.

    Attributes:
        density: object density (kg/m³); 850 gives the YCB mustard bottle, mug and drill masses
            (603 g, 118 g, 895 g) within 6 % from the procedural meshes' volumes.
        lateral_friction: hand-object and table-object Coulomb friction (GraspGen's 1.0).
        spinning_friction: torsional friction (m, the radius of the contact patch it models).
        rolling_friction: rolling resistance (m).
        joint_torque: the largest torque (N m) of each finger joint's motor. No iCub figure is
            published; 0.2 is the middle of the documented sweep 0.05–1.0 (about 5 N at a
            fingertip 4 cm from its joint).
        preset_torque: the largest torque (N m) holding the joints the synergy presets (thumb
            opposition and rotation, index adduction) at their angle: the iCub's are not
            back-drivable, so they are stiff, not torque-limited.
        joint_speed: the closing speed (rad/s) of each finger's widest joint (the others in
            proportion to their range, the synergy).
        stop_speed: the fingers have stopped when every flexion joint turns slower than this (rad/s).
        backoff: the fingers start this much more open than the static grasp (rad, widest joint):
            V-HACD's parts stand up to about 2.5 mm proud of the mesh the static grasp closed on.
        close_time: the longest closing (s); a finger that meets nothing reaches its limit sooner.
        rest_time: the grip rests on the table after closing (s), GraspGen's 1 s hold.
        lift_height, lift_time: lift along +z (m) and its duration (s): peak 0.49 m/s².
        shake_amplitude: ``A`` (m), half the peak-to-peak shake.
        shake_frequency: ``f`` (Hz); with ``A`` = 2 cm, 2 Hz: peak 3.2 m/s² (a third of g).
        shake_cycles: periods per axis (an integer: each axis ends where it started).
        shake_axes: world axes shaken in turn, from ``"x"``, ``"y"``, ``"z"`` (sideways, then up and down).
        hold_time: still time at the end (s).
        time_step: simulation step (s), PyBullet's default 1/240.
        threshold: the largest movement (m) of the object's centre of mass in the palm frame from
            the end of closing (so the settling counts) that is held; GraspQP's 3 cm is
            wider, the stricter 2 cm keeps a slid grasp apart from a firm one.
        hand_force: largest force (N) of the constraint that carries the hand.
        solver_iterations: the constraint solver's iterations per step.
        armature: rotor inertia (kg m²) added to every finger joint (MuJoCo's ``armature``; PyBullet
            has none): it damps the light phalanges' vibration under a stiff grip.

    Raises:
        ValueError: naming a field that is not a positive finite number (those of
            ``_MAY_BE_ZERO`` may be 0; cycles and iterations are integers) or an axis.
    """

    density: float = 850.0
    lateral_friction: float = 1.0
    spinning_friction: float = 0.003
    rolling_friction: float = 0.0001
    joint_torque: float = 0.2
    preset_torque: float = 5.0
    joint_speed: float = 2.0
    stop_speed: float = 0.05
    backoff: float = 0.1
    close_time: float = 1.5
    rest_time: float = 1.0
    lift_height: float = 0.10
    lift_time: float = 1.0
    shake_amplitude: float = 0.02
    shake_frequency: float = 2.0
    shake_cycles: int = 2
    shake_axes: Tuple[str, ...] = ("x", "z")
    hold_time: float = 0.5
    time_step: float = 1.0 / 240.0
    threshold: float = 0.02
    hand_force: float = 500.0
    solver_iterations: int = 100
    armature: float = 1e-4

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            name, value = field.name, getattr(self, field.name)
            if name == "shake_axes":
                if isinstance(value, str) or not value or any(axis not in AXES for axis in value):
                    raise ValueError(f"shake_axes must be a non-empty tuple of 'x', 'y', 'z', got {value!r}")
                object.__setattr__(self, name, tuple(value))
                continue
            number = not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)
            if not number or value < 0 or (value == 0 and name not in _MAY_BE_ZERO):
                raise ValueError(f"{name} must be a positive finite number, got {value!r}")
            if name in _INTEGERS and value != int(value):
                raise ValueError(f"{name} must be an integer, got {value!r}")

    def steps(self, seconds: float) -> int:
        """The number of simulation steps closest to ``seconds`` (at least one)."""
        return max(1, int(round(seconds / self.time_step)))

    @property
    def peak_lift_acceleration(self) -> float:
        """``h/2 · (π/T)²`` (m/s²) of the cosine lift."""
        return 0.5 * self.lift_height * (math.pi / self.lift_time) ** 2

    @property
    def peak_shake_acceleration(self) -> float:
        """``A (2πf)²`` (m/s²) of the shake."""
        return self.shake_amplitude * (2.0 * math.pi * self.shake_frequency) ** 2

    @property
    def shake_time(self) -> float:
        """Duration (s) of the whole shake: ``cycles / f`` per axis."""
        return len(self.shake_axes) * self.shake_cycles / self.shake_frequency

    @property
    def phases(self) -> Tuple[Tuple[str, float], ...]:
        """``(name, end time s)`` of rest, lift, shake and hold, from the end of closing."""
        ends, total = [], 0.0
        for name, length in (("rest", self.rest_time), ("lift", self.lift_time), ("shake", self.shake_time),
                             ("hold", self.hold_time)):
            total += length
            ends.append((name, total))
        return tuple(ends)

    @property
    def duration(self) -> float:
        """Simulated time (s) of one trial after closing."""
        return self.phases[-1][1]

    def phase_at(self, s: float) -> str:
        """The phase running ``s`` seconds after the end of closing."""
        return next((name for name, end in self.phases if s < end), "hold")

    def hand_offset(self, s: float) -> np.ndarray:
        """``(3,)`` displacement (m) of the hand from its grasp pose ``s`` seconds after closing."""
        offset = np.zeros(3)
        s = s - self.rest_time
        if s <= 0.0:
            return offset
        offset[2] = 0.5 * self.lift_height * (1.0 - math.cos(math.pi * min(s, self.lift_time) / self.lift_time))
        s -= self.lift_time
        if 0.0 < s < self.shake_time:
            per_axis = self.shake_cycles / self.shake_frequency
            axis = np.array(AXES[self.shake_axes[min(int(s // per_axis), len(self.shake_axes) - 1)]])
            offset += self.shake_amplitude * (1.0 - math.cos(2.0 * math.pi * self.shake_frequency * s)) * axis
        return offset

    def lift_acceleration(self, s: float) -> float:
        """Upward acceleration (m/s²) of the hand ``s`` seconds after closing during the lift (0 elsewhere)."""
        s = s - self.rest_time
        if not 0.0 < s < self.lift_time:
            return 0.0
        return self.peak_lift_acceleration * math.cos(math.pi * s / self.lift_time)

    def to_dict(self) -> Dict[str, Any]:
        """JSON form, with the peak accelerations and the duration it implies."""
        return {**dataclasses.asdict(self), "shake_axes": list(self.shake_axes),
                "peak_lift_acceleration": self.peak_lift_acceleration,
                "peak_shake_acceleration": self.peak_shake_acceleration, "duration": self.duration}


def parse_override(item: str) -> Tuple[str, Any]:
    """``"FIELD=VALUE"`` -> ``(field, value)`` of :class:`LiftAndShake`, as the command lines take it.

    A number may be a fraction (``time_step=1/160``); an integer field takes an int; ``shake_axes``
    takes comma-separated axes (``shake_axes=x,y``). The value itself is checked by the protocol.

    Raises:
        ValueError: naming the item, when it is not FIELD=VALUE with a protocol field, or its value
            is not a number.
    """
    name, sep, text = item.partition("=")
    fields = [field.name for field in dataclasses.fields(LiftAndShake)]
    if not sep or name not in fields or not text:
        raise ValueError(f"{item!r}: expected FIELD=VALUE with FIELD one of {', '.join(fields)}")
    if name == "shake_axes":
        return name, tuple(text.split(","))
    try:
        number = Fraction(text)
    except (ValueError, ZeroDivisionError):
        raise ValueError(f"{item!r}: {name} must be a number or a fraction") from None
    integer = name in _INTEGERS and number.denominator == 1
    return name, int(number) if integer else float(number)
