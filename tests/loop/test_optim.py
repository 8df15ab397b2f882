import pytest
import torch
from torch import nn

from ubotorch.loop.optim import optimize_acquisition, optimize_acquisition_direct


class Multimodal(nn.Module):
    """Several Gaussian bumps of different height on [-1, 2] x [0, 3]; f(X: b x 1 x d) -> b."""

    centers = torch.tensor([[-0.5, 0.5], [0.3, 2.2], [1.2, 1.0], [1.7, 2.6], [0.8, 0.2]])
    heights = torch.tensor([0.8, 1.0, 0.95, 0.9, 0.7])
    widths = torch.tensor([0.3, 0.15, 0.4, 0.2, 0.25])

    def __init__(self):
        super().__init__()
        self.calls = 0

    def forward(self, X):
        self.calls += 1
        x = X.squeeze(-2).unsqueeze(-2)  # b x 1 x d
        r2 = ((x - self.centers) ** 2).sum(-1)
        return (self.heights * torch.exp(-r2 / (2 * self.widths**2))).sum(-1) + 0.1 * torch.sin(5 * X[..., 0, 0])


def test_finds_dense_grid_optimum():
    f = Multimodal()
    bounds = torch.tensor([[-1.0, 0.0], [2.0, 3.0]])
    g0 = torch.linspace(-1, 2, 1201)
    g1 = torch.linspace(0, 3, 1201)
    grid = torch.stack(torch.meshgrid(g0, g1, indexing="ij"), -1).reshape(-1, 1, 2)
    with torch.no_grad():
        grid_best = f(grid).max()
    x, value = optimize_acquisition(f, bounds, num_restarts=10, raw_samples=256, seed=0)
    assert x.shape == (2,) and value.shape == ()
    assert value.item() >= grid_best.item() - 1e-3
    assert value.item() == pytest.approx(f(x.view(1, 1, 2)).item())


def test_direct_finds_dense_grid_optimum_deterministically():
    # The authors' optimiser (the ablation's "direct" switch): DIRECT-L, then an L-BFGS-B polish.
    f = Multimodal()
    bounds = torch.tensor([[-1.0, 0.0], [2.0, 3.0]])
    g0, g1 = torch.linspace(-1, 2, 1201), torch.linspace(0, 3, 1201)
    grid = torch.stack(torch.meshgrid(g0, g1, indexing="ij"), -1).reshape(-1, 1, 2)
    with torch.no_grad():
        grid_best = f(grid).max()
    x, value = optimize_acquisition_direct(f, bounds)
    assert value.item() >= grid_best.item() - 1e-3
    assert torch.all(x >= bounds[0]) and torch.all(x <= bounds[1])
    unpolished, raw_value = optimize_acquisition_direct(f, bounds, polish=False)
    assert value.item() >= raw_value.item()
    again, _ = optimize_acquisition_direct(f, bounds)
    assert torch.equal(x, again)


def test_bounds_respected_exactly_when_optimum_outside():
    class Linear(nn.Module):
        def forward(self, X):
            return X.squeeze(-2) @ torch.tensor([1.0, -2.0])

    bounds = torch.tensor([[0.0, 0.5], [0.25, 1.0]])
    x, _ = optimize_acquisition(Linear(), bounds, num_restarts=3, raw_samples=16, seed=1)
    torch.testing.assert_close(x, torch.tensor([0.25, 0.5]))
    assert torch.all(x >= bounds[0]) and torch.all(x <= bounds[1])


def test_all_starts_advance_in_one_batched_forward():
    f = Multimodal()
    shapes = []
    original = f.forward

    def recording(X):
        shapes.append(tuple(X.shape))
        return original(X)

    f.forward = recording
    optimize_acquisition(f, torch.tensor([[-1.0, 0.0], [2.0, 3.0]]), num_restarts=7, raw_samples=64, seed=2)
    assert shapes[0] == (64, 1, 2)  # the raw candidates, one call
    assert all(s == (7, 1, 2) for s in shapes[1:])  # every step evaluates all 7 starts together


def test_seeded_and_reproducible():
    f = Multimodal()
    bounds = torch.tensor([[-1.0, 0.0], [2.0, 3.0]])
    a = optimize_acquisition(f, bounds, seed=5)
    b = optimize_acquisition(f, bounds, seed=5)
    torch.testing.assert_close(a[0], b[0])


@pytest.mark.parametrize(
    "bounds, match",
    [
        (torch.tensor([[0.0, 1.0], [1.0, 1.0]]), "lower < upper"),
        (torch.tensor([0.0, 1.0]), "2 x d"),
        (torch.tensor([[0.0], [float("nan")]]), "finite"),
    ],
)
def test_bad_bounds(bounds, match):
    with pytest.raises(ValueError, match=f"bounds.*{match}|{match}"):
        optimize_acquisition(Multimodal(), bounds)


@pytest.mark.parametrize("raw_samples", [512, 100])
@pytest.mark.parametrize("chunk", [16, 64])
def test_raw_samples_in_chunks_equal_one_call(raw_samples, chunk):
    # The raw candidates go to the acquisition in chunks; the values must be those of one call.
    from ubotorch import GP, UnscentedExpectedImprovement, UnscentedTransform, sobol
    from ubotorch.loop.optim import _evaluate_in_chunks

    X = sobol(37, 2, seed=1)
    gp = GP(X, torch.sin(6 * X).sum(-1))
    gp.kernel.lengthscale = torch.linspace(0.1, 0.5, 10)[:, None].expand(-1, 2)  # m = 10 samples
    box = torch.tensor([[0.0, 0.0], [1.0, 1.0]])
    acquisition = UnscentedExpectedImprovement(gp, 0.5, UnscentedTransform(2, std=0.05, bounds=box))
    raw = sobol(raw_samples, 2, seed=2)
    with torch.no_grad():
        torch.testing.assert_close(_evaluate_in_chunks(acquisition, raw, chunk), acquisition(raw.unsqueeze(-2)),
                                   rtol=1e-13, atol=1e-15)
    with pytest.raises(ValueError, match="must map b x 1 x d to b"):
        _evaluate_in_chunks(lambda X: X.sum(-1), raw)


def test_raw_chunk_keeps_about_2_to_the_16_entries_per_call():
    from ubotorch.loop.optim import raw_chunk_for

    assert raw_chunk_for(5 * 10 * 100) == 16  # UEI, d = 2, 10 samples, n = 100
    assert raw_chunk_for(5 * 1 * 100) == 128
    assert raw_chunk_for(1) == 512 and raw_chunk_for(10**9) == 16


def test_polish_climbs_from_the_given_starts_only():
    # A concave quadratic with its maximum at (0.3, 0.8): every start reaches it; the value never
    # drops below the best start's.
    target = torch.tensor([0.3, 0.8], dtype=torch.float64)

    def bowl(X):
        return -((X.squeeze(-2) - target) ** 2).sum(-1)

    from ubotorch.loop.optim import polish

    box = torch.tensor([[0.0, 0.0], [1.0, 1.0]], dtype=torch.float64)
    x, value = polish(bowl, torch.tensor([[0.9, 0.1], [0.5, 0.5]], dtype=torch.float64), box)
    assert x.tolist() == pytest.approx(target.tolist(), abs=1e-6) and float(value) == pytest.approx(0.0, abs=1e-10)
    # The maximum outside the box: the answer is the box's nearest point, the starts bound it below.
    x, value = polish(lambda X: -((X.squeeze(-2) - 2.0) ** 2).sum(-1), torch.tensor([[0.2, 0.2]]).double(), box)
    assert x.tolist() == pytest.approx([1.0, 1.0])
