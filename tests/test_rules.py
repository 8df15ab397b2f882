"""ubotorch/rules.py: the "auto" rule, the library's default (the robust study's recommendation)."""
import pytest
import torch

from ubotorch import PRESETS, BayesianOptimizer, LoopConfig
from ubotorch.rules import AUTO_HIGH_DIM_RULE, AUTO_MAX_UT_DIM, make_rule, resolve_rule
from ubotorch.unscented import SphericalCubatureTransform, UnscentedTransform


@pytest.mark.parametrize("dim, expected", [(1, "ut"), (2, "ut"), (3, "ut"), (4, "cubature"), (6, "cubature"), (12, "cubature")])
def test_auto_is_the_unscented_transform_up_to_three_dimensions(dim, expected):
    assert (AUTO_MAX_UT_DIM, AUTO_HIGH_DIM_RULE) == (3, "cubature")
    assert resolve_rule("auto", dim) == expected
    assert resolve_rule("auto", dim, kappa=0.5) == "ut"  # a kappa asks for the unscented transform
    assert resolve_rule("gh-5", dim) == "gh-5" and resolve_rule("ut", dim) == "ut"
    rule = make_rule("auto", dim, std=0.05, seed=3)
    twin = make_rule(expected, dim, std=0.05, seed=3)
    assert type(rule) is type(twin)
    assert torch.equal(rule.weights, twin.weights) and torch.equal(rule.offsets, twin.offsets)


def test_auto_rejects_what_every_rule_rejects():
    with pytest.raises(ValueError, match="rule must be one of"):
        resolve_rule("automatic", 2)


@pytest.mark.parametrize("dim", [2, 4, 6])
def test_default_loop_and_presets(dim):
    bounds = torch.stack([torch.zeros(dim), torch.ones(dim)]).double()
    assert LoopConfig().rule == "auto" and all(preset.rule == "ut" for preset in PRESETS.values())
    default = BayesianOptimizer(bounds, input_noise_std=0.05)
    paper = BayesianOptimizer(bounds, PRESETS["ubo"], input_noise_std=0.05)
    assert isinstance(paper.transform, UnscentedTransform)
    assert isinstance(default.transform, UnscentedTransform if dim <= 3 else SphericalCubatureTransform)
    assert default.incumbent_transform is default.transform
    assert isinstance(BayesianOptimizer(bounds, input_noise_std=0.05, kappa=1.0).transform, UnscentedTransform)


def test_a_log_older_than_the_rule_option_resumes_with_the_unscented_transform():
    data = LoopConfig(rule="ut").to_dict()
    del data["rule"]
    assert LoopConfig.from_dict(data).rule == "ut"
