"""The solver-settings and protocol-sweep scripts: settings parsed and refused, summaries against hand counts."""
import math
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]



def test_a_setting_is_parsed_with_fractions_and_bad_ones_are_refused(script):
    solver = script("solver_settings")
    parsed = solver.parse_setting("time_step=1/160,solver_iterations=50")
    assert parsed == {"time_step": 1 / 160, "solver_iterations": 50} and isinstance(parsed["solver_iterations"], int)
    for bad in ("foo=1", "time_step", "time_step=-1/160", "solver_iterations=2.5"):
        with pytest.raises(ValueError):
            solver.parse_setting(bad)


def test_the_summary_counts_agreements_against_both_references(script):
    solver = script("solver_settings")
    # Four grasps: the setting agrees with the default on 3 (all but the last) and with MuJoCo on 2.
    grasps = [{"pybullet": {"held": h}, "mujoco": {"held": m, "displacement": s}}
              for h, m, s in ((True, True, 0.001), (False, False, 0.1), (True, False, 0.05), (False, True, 0.002))]
    default = [{"held": h, "slip": 0.0, "seconds": 1.0} for h in (True, False, True, False)]
    rows = [{"held": h, "slip": s, "seconds": 0.5} for h, s in ((True, 0.001), (False, 0.1), (True, 0.005), (True, 0.01))]
    e = solver.summarize(grasps, rows, default)
    assert (e["grasps"], e["held"], e["mujoco_held"]) == (4, 3, 2)
    assert e["agreement_default"] == 0.75 and e["agreement_committed"] == 0.75 and e["agreement_mujoco"] == 0.75
    assert e["over_default"] == 0.5 and e["seconds_per_trial"] == 0.5
    assert math.isclose(e["rank_correlation_mujoco"], 0.8)  # slips ranked 1 4 2 3 against 1 4 3 2: 1 - 6 · 2 / (4 · 15)


def test_the_sweep_reads_the_committed_answers(script):
    sweep = script("protocol_sweep")
    for name, folder in sweep.ANSWERS:
        x = sweep.final_answer(str(ROOT / folder), name)
        assert len(x) == 2 and all(0.0 <= v <= 1.0 for v in x)
    assert all(len(values) == 3 and sorted(values, key=float) == list(values) for values in sweep.SWEEPS.values())
