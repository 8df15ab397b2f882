"""``BayesianOptimizer`` and BoTorch's loop share one loop protocol: design, all-equal exploration, failures, resume."""
import pytest
import torch

pytest.importorskip("botorch")

from ubotorch import PRESETS, BayesianOptimizer  # noqa: E402
from ubotorch.experiments.loops.botorch_loop import BoTorchRobustLoop  # noqa: E402
from ubotorch.loop.protocol import Loop  # noqa: E402
from ubotorch.loop.records import JsonLines  # noqa: E402

BOUNDS = torch.tensor([[0.0, -1.0], [2.0, 1.0]], dtype=torch.float64)
CONFIG = PRESETS["ubo"].replace(n_init=3, input_noise_std=0.05, hyperparameters="map", seed=11, raw_samples=64,
                                num_restarts=2, on_failure=0.0)


def _loops(tmp_path, tag=""):
    return {"ubotorch": BayesianOptimizer(BOUNDS, CONFIG, log_path=tmp_path / f"ubo{tag}.jsonl"),
            "botorch": BoTorchRobustLoop(BOUNDS, CONFIG, n_w=3, log_path=tmp_path / f"botorch{tag}.jsonl")}


def _resume(name, path):
    if name == "ubotorch":
        return BayesianOptimizer.resume(path)
    return BoTorchRobustLoop.resume(path, CONFIG, n_w=3)


def _zero_then_fail(x):
    # equal values everywhere, and the 5th evaluation fails (it enters the model as 0)
    _zero_then_fail.calls += 1
    if _zero_then_fail.calls == 5:
        raise RuntimeError("simulator crashed")
    return 0.0


def test_both_loops_implement_the_one_protocol():
    for cls in (BayesianOptimizer, BoTorchRobustLoop):
        assert issubclass(cls, Loop)
        for name in ("ask", "tell", "run", "_replay", "_farthest_candidate", "_model_value"):
            assert getattr(cls, name) is getattr(Loop, name), (cls, name)


def test_with_all_values_equal_both_loops_explore_the_same_points(tmp_path):
    runs = {}
    for name, loop in _loops(tmp_path).items():
        _zero_then_fail.calls = 0
        loop.run(_zero_then_fail, 4, progress=False)
        runs[name] = [(r.x, r.phase, r.y, r.failed) for r in loop.history]
    ubo = runs["ubotorch"]
    assert [phase for _, phase, _, _ in ubo] == ["init"] * 3 + ["explore"] * 4
    assert [failed for *_, failed in ubo] == [False] * 4 + [True] + [False] * 2
    points = [tuple(x) for x, *_ in ubo]
    assert len(set(points)) == len(points)  # no design point evaluated twice
    assert runs["botorch"] == ubo


def test_both_loops_resume_to_the_records_of_an_uninterrupted_run(tmp_path):
    uninterrupted = {}
    for name, loop in _loops(tmp_path, "-whole").items():
        _zero_then_fail.calls = 0
        loop.run(_zero_then_fail, 4, progress=False)
        uninterrupted[name] = [(r.x, r.phase, r.y, r.failed, r.error) for r in loop.history]
    for name, loop in _loops(tmp_path, "-cut").items():
        _zero_then_fail.calls = 0
        loop.run(_zero_then_fail, 1, progress=False)  # stops after 4 of the 7 evaluations
        resumed = _resume(name, loop.log_path)
        assert resumed.num_evaluations == 4
        resumed.run(_zero_then_fail, 4, progress=False)  # its 5th call fails, as in the whole run
        records = [r for r in JsonLines(loop.log_path).read() if not isinstance(r, dict)]
        assert [(r.x, r.phase, r.y, r.failed, r.error) for r in records] == uninterrupted[name]
    assert uninterrupted["botorch"] == uninterrupted["ubotorch"]


def test_both_loops_raise_a_failure_when_told_to_after_recording_it(tmp_path):
    for name, loop in _loops(tmp_path).items():
        loop.config = loop.config.replace(on_failure="raise")
        with pytest.raises(RuntimeError, match="evaluation 0 .* failed: objective returned nan"):
            loop.tell(loop.ask(), float("nan"))
        assert loop.history[-1].failed and not loop._Y
