"""``ubotorch reproduce hold``: the protocol the issue of grasps that hold fixes, problems that measure and
validate under the physical pose noise, and the per-object summary read from the folder's files."""
import json

import pytest

from ubotorch.experiments.studies import hold
from ubotorch.experiments.studies.protocols import HOLD, PHYSICAL_NOISE, STUDIES


def test_the_protocol_is_the_papers_budget_on_the_hold_margin_for_six_objects():
    assert sorted(name.split("~")[0] for name in HOLD) == ["bottle", "bunny", "carton", "drill", "glass", "mug"]
    for protocol in HOLD.values():
        assert (protocol.loop["n_init"], protocol.n_iter, protocol.loop["input_noise_std"]) == (40, 60, 0.03)
        assert protocol.methods == ("bo", "ubo") and protocol.simulator["metric"] == "hold-margin"
        assert protocol.simulator["noise"] == PHYSICAL_NOISE == "joints:0.5deg"
    study = STUDIES["hold"]
    assert study.default_runs == 20 and study.report == "ubotorch.experiments.studies.hold:make_report"


def test_a_problem_scores_the_hold_margin_and_is_validated_under_the_pose_noise():
    problem = hold.make_problem("bunny~hold")
    assert problem.pose_noise == "joints:0.5deg" and problem.objective.simulator.metric == "hold-margin"
    assert problem.bounds.tolist() == [[0.0, 0.0], [1.0, 1.0]]
    figures = problem.robustness(problem.bounds.mean(0), 3, 0)
    assert set(figures) >= {"mean", "worst", "std", "force_closure"}
    assert figures == problem.robustness(problem.bounds.mean(0), 3, 0)  # seeded
    with pytest.raises(ValueError, match="problem must be one of"):
        hold.make_problem("glass")


def test_the_summary_reads_the_metric_check_and_the_validation_per_object(tmp_path):
    (tmp_path / "metrics.json").write_text(json.dumps({"objects": {"glass": {
        "spearman": {"hold_margin": 0.7, "ferrari_canny": 0.6}, "auroc": {"hold_margin": 0.9, "ferrari_canny": 0.8}}}}))
    (tmp_path / "validation.json").write_text(json.dumps({"problems": {"glass~hold": {
        "methods": {"bo": {"mean": 0.4}, "ubo": {"mean": 0.6}}, "ubo_vs_bo": {"pairs": 5, "wilcoxon_p": 0.03}}}}))
    summary = {"glass~hold": {}, "mug~hold": {}, "p_values": {}}
    objects = hold.hold_objects(tmp_path, summary)["objects"]
    assert objects["glass"] == {"spearman": {"hold_margin": 0.7, "ferrari_canny": 0.6},
                                "auroc": {"hold_margin": 0.9, "ferrari_canny": 0.8},
                                "held_bo": 0.4, "held_ubo": 0.6, "p": 0.03, "pairs": 5}
    # An object whose answers are not validated yet, and no metric check: all None, nothing invented.
    assert objects["mug"] == dict.fromkeys(("spearman", "auroc", "held_bo", "held_ubo", "p", "pairs"))


def test_the_rule_study_runs_the_hold_protocol_on_the_side_wrap_rule_with_the_guarded_approach():
    from simulators.objects.placement_rules import side_wrap_placement
    from simulators.objects.resolve import resolve_object
    from ubotorch.experiments.framework.spec import make_specs
    from ubotorch.experiments.studies.protocols import HOLD_RULE

    assert sorted(HOLD_RULE) == sorted(f"{name}~side-wrap" for name in HOLD)
    for name, protocol in HOLD_RULE.items():
        base = HOLD[name.rpartition("~")[0]]
        assert (protocol.loop, protocol.n_iter, protocol.methods) == (base.loop, base.n_iter, base.methods)
        assert protocol.seed_problem == name.rpartition("~")[0]
    simulator = hold.make_problem("carton~hold~side-wrap").objective.simulator
    rule = side_wrap_placement(resolve_object("carton")[2])
    assert (simulator.placement.facet, simulator.placement.thumb) == (rule.facet, rule.thumb)
    assert simulator.placement.approach == "contact" and simulator.metric == "hold-margin"
    # Pair by pair, the runs have the seeds of the default placement's runs.
    factory = STUDIES["hold-rule"].factory
    rule_specs = make_specs(HOLD_RULE, factory, ["glass~hold~side-wrap"], 2)
    default_specs = make_specs(HOLD, factory, ["glass~hold"], 2)
    assert [s.loop.seed for s in rule_specs] == [s.loop.seed for s in default_specs]


def test_a_facet_narrower_than_the_fingers_keeps_a_range_the_noise_maps_to():
    """The drill's side facet is narrower than the four fingers: the rule's grasp centre keeps the
    facet's middle quarter along the thumb's axis, and the physical noise still has a covariance."""
    import torch

    from simulators.grasp.physical import physical_noise

    simulator = hold.make_problem("drill~hold~side-wrap").objective.simulator
    facet, thumb = simulator.obb.facet(simulator.placement.facet), simulator.placement.thumb
    half = (facet.half_u, facet.half_v)[thumb % 2]
    assert half < simulator.placement.inset
    assert float(simulator.pose.half_ranges[thumb % 2]) == pytest.approx(half / 4)
    covariance = physical_noise(simulator, "joints:0.5deg").centre_covariance
    assert bool(torch.isfinite(covariance).all()) and float(torch.linalg.eigvalsh(covariance).min()) > 0
