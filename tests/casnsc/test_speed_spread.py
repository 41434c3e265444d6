"""A speed error in the pattern candidates' std (``speed_spread``): the along-track residual
(known answers), its fit on training windows, the observation's own pace change, and the
estimator's std with and without them."""

import numpy as np
import pytest
import torch
from conftest import TEST_FIT
from helpers import decision_windows

from bayes_casnsc import CASNSC, Track
from bayes_casnsc.behaviours.rollouts import MIN_WINDOWS, along_track_std
from bayes_casnsc.casnsc.fitting import fit_speed_spread
from bayes_casnsc.casnsc.rollout import observed_speed_spread, with_speed_spread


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


def test_observed_speed_spread_known_answer():
    """Two speed estimates 0.4 m/s apart part by 0.4 t metres along the track."""
    t = torch.tensor([0.5, 1.0, 5.0], dtype=torch.float64)
    out = observed_speed_spread(torch.tensor([[0.4], [0.0]], dtype=torch.float64), t)
    assert out.shape == (2, 1, 3)
    torch.testing.assert_close(out[0, 0], 0.4 * t / np.sqrt(2))
    torch.testing.assert_close(out[1, 0], torch.zeros(3, dtype=torch.float64))


@pytest.mark.parametrize("spread", ["training", "observed"])
def test_estimator_std_carries_the_spread(spread, small_dataset, tmp_path):
    """Same paths and weights; each candidate's std is sqrt(std^2 + sigma_v^2) (the count
    model: no std factor), sigma_v the fitted ``speed_std_`` or the observation's own pace
    change; fitted, saved and loaded with the model."""
    from bayes_casnsc.kinematics import chord_velocity, observed_speed, unit_velocity

    kw = dict(feature_set="casnsc3", rollout_speed="chord", **TEST_FIT)
    a = CASNSC(**kw).fit(small_dataset.train, small_dataset.scene)
    b = CASNSC(speed_spread=spread, **kw).fit(small_dataset.train, small_dataset.scene)
    assert a.speed_std_ is None
    assert (b.speed_std_ is None) == (spread == "observed")
    H = 50
    t = b.dt * np.arange(1, H + 1)
    for w in decision_windows(small_dataset, 3):
        pa = a.predict(w.observed, small_dataset.scene, w.t_now)
        pb = b.predict(w.observed, small_dataset.scene, w.t_now)
        np.testing.assert_allclose(pb.paths, pa.paths, atol=1e-12)
        np.testing.assert_allclose(pb.weights, pa.weights, atol=1e-12)
        if spread == "training":
            sigma = b.speed_std_
        else:  # the observation's mean moving speed against its chord speed
            xy = w.observed.xy[-26:]
            _, speed, moving = unit_velocity(xy, b.dt, b.min_speed)
            pace = abs(observed_speed(speed, moving)
                       - np.linalg.norm(chord_velocity(xy, b.dt)))
            sigma = pace * t / np.sqrt(2)
        np.testing.assert_allclose(pb.std, np.sqrt(pa.std ** 2 + sigma ** 2), atol=1e-9)
    loaded = CASNSC.load(b.save(tmp_path / "m.pt"))
    assert loaded.get_params()["speed_spread"] == spread
    if spread == "training":
        assert b.speed_std_.shape == (H,) and b.speed_std_[-1] > 0
        np.testing.assert_array_equal(loaded.speed_std_, b.speed_std_)
    with pytest.raises(ValueError, match="speed_spread"):
        CASNSC(speed_spread=True).fit(small_dataset.train)
    if spread == "observed":  # switched after fitting: no spread was fitted
        w = decision_windows(small_dataset, 1)[0]
        with pytest.raises(ValueError, match="refit"):
            b.set_params(speed_spread="training").predict(w.observed, small_dataset.scene,
                                                          w.t_now)
