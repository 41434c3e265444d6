"""The GP input transform ``z = (x - shift) / scale``: the same in the cached posterior, the
GP bank and the stock gpytorch model; fits are translation invariant; old states load."""

import gpytorch
import numpy as np
import pytest
import torch

from bayes_casnsc.patterns import GPBank, GPConfig, GPPosterior, InputTransform, fit_motion_gp

BIG = 1e9
UTM = np.array([512345.0, 4412345.0])


def flow_data(n=120, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-5, 5, size=(n, 2))
    ang = 0.2 * X[:, 0]
    U = np.c_[np.cos(ang), np.sin(ang)] + 0.05 * rng.normal(size=(n, 2))
    # on the grid of floats at 1e9 (spacing 2^-23 m), so that every shift below is exact
    return (X + BIG) - BIG, U


def _paths(post, Xs):
    """Mean and variance ``(m, 2)`` at ``Xs`` by the three evaluation paths."""
    m1, v1 = post.predict(Xs)
    m2, v2 = GPBank([post]).predict(0, Xs)
    model, _ = post.gpytorch_model()
    with torch.no_grad(), gpytorch.settings.fast_computations(False, False, False):
        out = model(Xs.expand(1, 2, *Xs.shape))
    return [(m1, v1), (m2, v2), (out.mean[0].T, out.variance[0].T)]


def test_a_scaled_transform_equals_scaled_length_scales():
    X, U = flow_data()
    X, Y = torch.from_numpy(X), torch.from_numpy(U.T.copy())
    ls = torch.tensor([[1.5, 2.0], [1.0, 3.0]], dtype=torch.float64)
    os_ = torch.tensor([0.7, 0.4], dtype=torch.float64)
    noise = torch.tensor([0.01, 0.02], dtype=torch.float64)
    shift = torch.tensor([3.0, -7.0], dtype=torch.float64)
    scale = torch.tensor([2.0, 0.5], dtype=torch.float64)
    plain = GPPosterior.build(X, Y, ls, os_, noise)
    moved = GPPosterior.build(X, Y, ls / scale, os_, noise, InputTransform(shift, scale))
    assert plain.transform.is_identity and not moved.transform.is_identity
    torch.testing.assert_close(moved.feature_lengthscale, ls)
    torch.testing.assert_close(moved.Z, (X - shift) / scale)
    Xs = torch.from_numpy(np.random.default_rng(1).uniform(-6, 6, size=(30, 2)))
    for (ma, va), (mb, vb) in zip(_paths(plain, Xs), _paths(moved, Xs)):
        torch.testing.assert_close(ma, mb, atol=1e-9, rtol=1e-9)
        torch.testing.assert_close(va, vb, atol=1e-9, rtol=1e-9)


@pytest.mark.parametrize("offset", [UTM, np.array([BIG, BIG])], ids=["utm", "1e9"])
def test_fit_and_all_paths_are_translation_invariant(offset):
    X, U = flow_data()
    cfg = GPConfig(n_iter=20)
    base = fit_motion_gp(X, U, cfg)
    far = fit_motion_gp(X + offset, U, cfg)  # NotPSDError at 1e9 without the centring
    torch.testing.assert_close(far.transform.shift, base.transform.shift + torch.from_numpy(offset))
    for name in ("lengthscale", "outputscale", "noise"):
        torch.testing.assert_close(getattr(far, name), getattr(base, name), rtol=1e-6, atol=0)
    Xs = np.random.default_rng(2).uniform(-6, 6, size=(25, 2))
    Xs = (Xs + BIG) - BIG
    near_paths = _paths(base, torch.from_numpy(Xs))
    far_paths = _paths(far, torch.from_numpy(Xs + offset))
    for (ma, va), (mb, vb) in zip(near_paths, far_paths):
        torch.testing.assert_close(mb, ma, atol=1e-6, rtol=0)
        torch.testing.assert_close(vb, va, atol=1e-6, rtol=0)


def test_state_round_trip_and_a_state_saved_before_the_transform():
    X, U = flow_data()
    post = fit_motion_gp(X + UTM, U, GPConfig(n_iter=10))
    state = post.to_state()
    assert set(state) >= {"input_shift", "input_scale"}
    back = GPPosterior.from_state(state)
    Xs = torch.from_numpy(X[:9] + UTM + 0.3)
    torch.testing.assert_close(back.predict(Xs), post.predict(Xs))
    # a model file written before the transform existed: no keys, the identity. A stationary
    # kernel gives the same posterior on uncentred inputs (here near the origin)
    post0 = fit_motion_gp(X, U, GPConfig(n_iter=10))
    old = {k: v for k, v in post0.to_state().items() if not k.startswith("input_")}
    legacy = GPPosterior.from_state(old)
    assert legacy.transform.is_identity
    Xs = torch.from_numpy(X[:9] + 0.3)
    for a, b in zip(legacy.predict(Xs), post0.predict(Xs)):
        torch.testing.assert_close(a, b, atol=1e-9, rtol=1e-9)


def test_bad_transforms():
    with pytest.raises(ValueError, match="positive"):
        InputTransform(torch.zeros(2), torch.tensor([1.0, 0.0]))
    with pytest.raises(ValueError, match=r"shift \(d,\) and scale \(d,\)"):
        InputTransform(torch.zeros(2), torch.ones(3))
    with pytest.raises(ValueError, match="finite"):
        InputTransform(torch.tensor([np.nan, 0.0]), torch.ones(2))
    with pytest.raises(ValueError, match="2 features applied to inputs with 3"):
        InputTransform.identity(2).apply(torch.zeros(4, 3))


def test_a_model_file_without_input_transforms_loads(fitted_asnsc, small_dataset, tmp_path):
    """A model file written before the transform existed (its GP states lack ``input_shift``
    and ``input_scale``) loads with the identity and predicts as before (measured against a
    file written by the code before the change: 2.5e-14 m, weights equal)."""
    from helpers import decision_windows

    from bayes_casnsc import CASNSC

    path = fitted_asnsc.save(tmp_path / "new.pt")
    state = torch.load(path, weights_only=True)
    for st in state["gps"].values():
        del st["input_shift"], st["input_scale"]
    torch.save(state, tmp_path / "old.pt")
    old = CASNSC.load(tmp_path / "old.pt")
    assert all(gp.transform.is_identity for gp in old.gps_.values())
    assert not any(gp.transform.is_identity for gp in fitted_asnsc.gps_.values())
    wins = decision_windows(small_dataset, 4)
    args = ([w.observed for w in wins], None, [w.t_now for w in wins])
    a, b = fitted_asnsc.predict_batch(*args), old.predict_batch(*args)
    np.testing.assert_allclose(b.paths.numpy(), a.paths.numpy(), atol=1e-9)
    np.testing.assert_allclose(b.weights.numpy(), a.weights.numpy(), atol=1e-9)
