import pytest
import torch

from ubotorch.design import latin_hypercube, sobol


@pytest.mark.parametrize("n, d", [(1, 1), (5, 1), (10, 3), (40, 2)])
def test_latin_hypercube_strata(n, d):
    X = latin_hypercube(n, d, seed=0)
    assert X.shape == (n, d) and X.dtype == torch.float64
    assert torch.all((X >= 0) & (X < 1))
    for j in range(d):  # each of the n strata of each axis holds exactly one point
        assert sorted((X[:, j] * n).floor().long().tolist()) == list(range(n))


def test_seeds():
    assert torch.equal(latin_hypercube(8, 2, seed=3), latin_hypercube(8, 2, seed=3))
    assert not torch.equal(latin_hypercube(8, 2, seed=3), latin_hypercube(8, 2, seed=4))
    assert torch.equal(sobol(16, 2, seed=1), sobol(16, 2, seed=1))


def test_bad_sizes():
    with pytest.raises(ValueError, match="n must"):
        latin_hypercube(0, 2)
    with pytest.raises(ValueError, match="d must"):
        sobol(4, 0)


@pytest.mark.parametrize("default", [torch.float32, torch.float64])
def test_sobol_does_not_depend_on_the_default_dtype(default):
    # The engine's first point is computed at construction in the default dtype (the conftest sets
    # float64); a float32-default process (the CLI) must draw the very same points.
    previous = torch.get_default_dtype()
    torch.set_default_dtype(torch.float32)
    try:
        reference = torch.quasirandom.SobolEngine(3, scramble=True, seed=5).draw(8, dtype=torch.float64)
    finally:
        torch.set_default_dtype(previous)
    torch.set_default_dtype(default)
    try:
        assert torch.equal(sobol(8, 3, seed=5), reference)
        assert torch.get_default_dtype() == default
    finally:
        torch.set_default_dtype(previous)
