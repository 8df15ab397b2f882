"""LoopConfig: every option checked once, naming it; the presets; the log round trip."""
import pytest
import torch

from ubotorch import PRESETS, BayesianOptimizer, LoopConfig


@pytest.mark.parametrize("option, value", [
    ("input_noise_std", -0.1), ("incumbent", "worst"), ("hyperparameters", "hmc"), ("n_init", 0), ("n_init", 2.5),
    ("noise", float("nan")), ("signal_variance", 0.0), ("on_failure", "ignore"), ("num_samples", 0),
    ("burn_in", -1), ("kernel", "linear"), ("kappa", float("inf")), ("raw_samples", 0),
    ("sigma_point_boundary", "clamp"), ("prior_mean", "median"), ("ei_bias", -1.0), ("optimizer", "adam"),
    ("acquisition", "no-such-acquisition"),
])
def test_a_bad_option_is_named(option, value):
    with pytest.raises(ValueError, match=option):
        LoopConfig(**{option: value})


def test_only_the_broken_options_are_named():
    with pytest.raises(ValueError) as error:
        LoopConfig(n_init=0, beta=-1.0)
    message = str(error.value)
    assert "n_init" in message and "beta" in message and "input_noise_std" not in message


def test_unknown_option_is_an_error():
    with pytest.raises(TypeError, match="n_inti"):
        PRESETS["ubo"].replace(n_inti=5)
    with pytest.raises(TypeError, match="n_inti"):
        BayesianOptimizer(torch.tensor([[0.0], [1.0]]), n_inti=5)


def test_presets():
    assert (PRESETS["bo"].acquisition, PRESETS["bo"].incumbent) == ("ei", "best")
    assert (PRESETS["ubo"].acquisition, PRESETS["ubo"].incumbent) == ("uei", "unscented")
    paper = PRESETS["paper"]
    assert (paper.acquisition, paper.incumbent, paper.sigma_point_boundary, paper.prior_mean,
            paper.lengthscale_prior_loc, paper.optimizer, paper.burn_in) == (
                "uei", "unscented", "none", "zero", 1.0, "direct", 100)
    assert PRESETS["paper-bo"].acquisition == "ei" and PRESETS["paper-bo"].prior_mean == "zero"
    # The library's defaults are the committed reproductions' settings, but for the boundary model:
    # the library's noise lands where it falls, every preset resets it (sigma points included).
    default = LoopConfig()
    assert (default.sigma_point_boundary, default.prior_mean, default.lengthscale_prior_loc, default.ei_bias,
            default.optimizer, default.burn_in) == (None, "empirical", 1.0, 0.0, "lbfgs", 20)
    assert (default.boundary, default.sigma_point_model) == ("extend", "extend")
    for name, preset in PRESETS.items():
        assert preset.boundary == "reset", name
        assert preset.sigma_point_model == ("extend" if name.startswith("paper") else "reset"), name


def test_round_trip_and_keyword_constructor_agree(tmp_path):
    config = PRESETS["ubo"].replace(n_init=3, seed=7, kappa=0.5, signal_variance=2.0)
    assert LoopConfig.from_dict(config.to_dict()) == config
    bounds = torch.tensor([[0.0], [1.0]])
    by_keywords = BayesianOptimizer(bounds, acquisition="uei", incumbent="unscented", rule="ut", n_init=3, seed=7,
                                    kappa=0.5, signal_variance=2.0, boundary="reset", sigma_point_boundary="reset",
                                    lengthscale_floor="none")
    assert by_keywords.config == BayesianOptimizer(bounds, config).config == config


def test_custom_acquisition_must_be_passed_to_from_dict():
    def factory(model):
        return None

    data = LoopConfig(acquisition=factory).to_dict()
    assert data["acquisition_is_name"] is False and data["acquisition"].endswith("factory")
    with pytest.raises(ValueError, match="custom acquisition"):
        LoopConfig.from_dict(data)
    assert LoopConfig.from_dict(data, acquisition=factory).acquisition is factory


def test_a_log_older_than_an_option_resumes_with_what_ran_then():
    # Logs from before the rule, the boundary models and the lengthscale options ran the unscented
    # transform, the reset rule and unfloored lengthscales, whatever the defaults are now.
    data = PRESETS["ubo"].to_dict()
    for name in ("rule", "boundary", "lengthscale_prior", "lengthscale_floor"):
        data.pop(name)
    config = LoopConfig.from_dict(data)
    assert (config.rule, config.boundary, config.lengthscale_prior, config.lengthscale_floor) == \
        ("ut", "reset", "normal", "none")
    assert LoopConfig().lengthscale_floor == "noise" and LoopConfig().incumbent == "continuous"
