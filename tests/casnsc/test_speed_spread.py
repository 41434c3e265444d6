"""The constant-velocity model's speed error in the pattern candidates' std
(``speed_spread=True``): the along-track residual (known answers), its fit on training
windows, and the estimator's std with and without it."""

import numpy as np
import pytest
import torch
from conftest import TEST_FIT
from helpers import decision_windows

from bayes_casnsc import CASNSC, Track
from bayes_casnsc.behaviours.rollouts import MIN_WINDOWS, along_track_std
from bayes_casnsc.casnsc.fitting import fit_speed_spread
from bayes_casnsc.casnsc.rollout import with_speed_spread


def test_along_track_std_known_answer():
    """Only the residual's part along each window's heading counts, per axis (/2)."""
    H, N = 4, 6
    rng = np.random.default_rng(0)
    ang = rng.uniform(-np.pi, np.pi, N)
    u = np.c_[np.cos(ang), np.sin(ang)]  # (N, 2)
    n = np.c_[-u[:, 1], u[:, 0]]  # normals
    paths = rng.normal(size=(N, H, 2))
    a = np.arange(1, H + 1) * 0.3  # along-track error of each step
    fut = paths + a[None, :, None] * u[:, None, :] + 5.0 * n[:, None, :]  # plus cross-track
    np.testing.assert_allclose(along_track_std(paths, fut, u), a / np.sqrt(2), atol=1e-12)
    # rows without a heading are left out; too few windows measure nothing
    u0 = u.copy()
    u0[0] = 0.0
    np.testing.assert_allclose(along_track_std(paths, fut, u0), a / np.sqrt(2), atol=1e-12)
    few = along_track_std(paths[:MIN_WINDOWS - 1], fut[:MIN_WINDOWS - 1], u[:MIN_WINDOWS - 1])
    np.testing.assert_array_equal(few, np.zeros(H))


def test_fit_speed_spread_is_zero_at_constant_velocity_and_grows_with_pace_changes():
    dt, obs_s, horizon_s = 0.1, 2.5, 5.0
    t = np.arange(0, 12, dt)
    steady = [Track(f"s{i}", t, np.c_[1.2 * t + i, 0.5 * t - i]) for i in range(5)]
    sp = fit_speed_spread(steady, dt=dt, obs_s=obs_s, horizon_s=horizon_s)
    assert sp.shape == (50,)
    np.testing.assert_allclose(sp, 0.0, atol=1e-9)
    # pedestrians who speed up: the error grows along the horizon
    x = 0.8 * t + 0.05 * t ** 2
    faster = [Track(f"f{i}", t, np.c_[x + i, np.zeros_like(t) + i]) for i in range(5)]
    sp = fit_speed_spread(faster, dt=dt, obs_s=obs_s, horizon_s=horizon_s)
    assert np.all(np.diff(sp) > 0) and sp[-1] > 0.3


def test_with_speed_spread_adds_in_quadrature():
    std = torch.tensor([[3.0, 0.0]], dtype=torch.float64)
    out = with_speed_spread(std, torch.tensor([4.0, 2.0], dtype=torch.float64))
    torch.testing.assert_close(out, torch.tensor([[5.0, 2.0]], dtype=torch.float64))
    assert with_speed_spread(std, None) is std


def test_estimator_std_carries_the_spread(small_dataset, tmp_path):
    """Same paths and weights; each candidate's std is sqrt(std^2 + speed_std_^2) (the
    count model: no std factor); fitted, saved and loaded with the model."""
    kw = dict(feature_set="casnsc3", rollout_speed="chord", **TEST_FIT)
    a = CASNSC(**kw).fit(small_dataset.train, small_dataset.scene)
    b = CASNSC(speed_spread=True, **kw).fit(small_dataset.train, small_dataset.scene)
    assert a.speed_std_ is None and b.speed_std_.shape == (50,) and b.speed_std_[-1] > 0
    for w in decision_windows(small_dataset, 3):
        pa = a.predict(w.observed, small_dataset.scene, w.t_now)
        pb = b.predict(w.observed, small_dataset.scene, w.t_now)
        np.testing.assert_allclose(pb.paths, pa.paths, atol=1e-12)
        np.testing.assert_allclose(pb.weights, pa.weights, atol=1e-12)
        np.testing.assert_allclose(pb.std, np.sqrt(pa.std ** 2 + b.speed_std_ ** 2),
                                   atol=1e-12)
    loaded = CASNSC.load(b.save(tmp_path / "m.pt"))
    np.testing.assert_array_equal(loaded.speed_std_, b.speed_std_)
    assert loaded.get_params()["speed_spread"] is True
    with pytest.raises(TypeError, match="speed_spread"):
        CASNSC(speed_spread="yes").fit(small_dataset.train)
