"""The batched tensor path against the step-by-step references (tests/reference.py and the
gpytorch loop)."""

import numpy as np
import pytest
import torch
from helpers import decision_windows
from reference import assert_predict_matches_loop, loop_predict

from bayes_casnsc import CASNSC, Track
from bayes_casnsc.casnsc.reference import gpytorch_reference_predict
from bayes_casnsc.features import FeatureSet, get_feature_set, register_feature_set
from bayes_casnsc.patterns import GPBank, entry_layout


@pytest.mark.parametrize("fixture", ["fitted_asnsc", "fitted_casnsc3"])
def test_batched_path_equals_numpy_loop(fixture, request, small_dataset):
    model = request.getfixturevalue(fixture)
    for win in decision_windows(small_dataset, 4):
        assert_predict_matches_loop(model, win, small_dataset.scene)


def test_batched_path_matches_gpytorch(fitted_casnsc3, small_dataset):
    """Stated tolerance: 1e-6 m on paths and std, 1e-6 relative on log likelihoods."""
    win = decision_windows(small_dataset, 1)[0]
    pred = fitted_casnsc3.predict(win.observed, small_dataset.scene, win.t_now)
    ref = gpytorch_reference_predict(fitted_casnsc3, win.observed, small_dataset.scene, win.t_now)
    np.testing.assert_array_equal(pred.atoms, ref.atoms)
    np.testing.assert_allclose(pred.paths, ref.paths, atol=1e-6)
    np.testing.assert_allclose(pred.std, ref.std, atol=1e-6)
    np.testing.assert_allclose(pred.log_likelihoods, ref.log_likelihoods, rtol=1e-6)
    np.testing.assert_allclose(pred.weights, ref.weights, atol=1e-6)


def test_bank_mean_and_variance_match_gpytorch(fitted_casnsc3):
    import gpytorch

    keys = sorted(fitted_casnsc3.gps_)[:5]
    bank = GPBank([fitted_casnsc3.gps_[k] for k in keys])
    for g, k in enumerate(keys):
        gp = fitted_casnsc3.gps_[k]
        Xs = gp.X[:7] + 0.3
        mean, var = bank.predict(g, Xs)
        m, _ = gp.gpytorch_model()
        with torch.no_grad(), gpytorch.settings.fast_computations(False, False, False):
            out = m(Xs.expand(1, 2, *Xs.shape))
        torch.testing.assert_close(mean, out.mean[0].T, atol=1e-6, rtol=1e-6)
        torch.testing.assert_close(var, out.variance[0].T, atol=1e-6, rtol=1e-5)


def test_predict_batch_padded_and_equal_to_predict(fitted_casnsc3, small_dataset):
    wins = decision_windows(small_dataset, 6)
    b = fitted_casnsc3.predict_batch([w.observed for w in wins], small_dataset.scene,
                                     [w.t_now for w in wins])
    P, J = b.weights.shape
    assert P == len(wins) and b.paths.shape == (P, J, 50, 2) and b.mask.shape == (P, J)
    torch.testing.assert_close(b.weights.sum(1), torch.ones(P, dtype=b.weights.dtype))
    assert torch.all(b.weights[~b.mask] == 0)
    for i, w in enumerate(wins):
        one = fitted_casnsc3.predict(w.observed, small_dataset.scene, w.t_now)
        m = b.mask[i].numpy()
        np.testing.assert_allclose(b.paths[i].numpy()[m], one.paths, atol=1e-9)
        np.testing.assert_allclose(b.weights[i].numpy()[m], one.weights, atol=1e-9)
    assert set(b.timing) >= {"source_s", "rollout_s", "total_s"}


def test_float32_close_to_float64(fitted_casnsc3, small_dataset):
    wins = decision_windows(small_dataset, 3)
    args = ([w.observed for w in wins], small_dataset.scene, [w.t_now for w in wins])
    b64 = fitted_casnsc3.predict_batch(*args)
    b32 = fitted_casnsc3.predict_batch(*args, dtype=torch.float32)
    assert b32.paths.dtype == torch.float32
    np.testing.assert_allclose(b32.paths.double().numpy(), b64.paths.numpy(), atol=2e-3)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device on this machine")
def test_cuda_same_results(fitted_casnsc3, small_dataset):  # pragma: no cover - needs a GPU
    wins = decision_windows(small_dataset, 3)
    args = ([w.observed for w in wins], small_dataset.scene, [w.t_now for w in wins])
    cpu = fitted_casnsc3.predict_batch(*args)
    gpu = fitted_casnsc3.predict_batch(*args, device="cuda")
    np.testing.assert_allclose(gpu.paths.cpu().numpy(), cpu.paths.numpy(), atol=1e-8)


def test_custom_feature_set_without_batch_program(small_dataset):
    """A registered feature set with only a numpy function uses the numpy fallback."""
    fs = FeatureSet("test_shifted_xy", ("x", "y"), lambda xy, t, s: xy + 1.0)
    register_feature_set(fs, overwrite=True)
    model = CASNSC(feature_set="test_shifted_xy", n_atoms=8, gp_iters=5, max_points_per_gp=60,
                   dict_max_iter=30).fit(small_dataset.train[:40])
    win = decision_windows(small_dataset, 1)[0]
    pred = model.predict(win.observed, None, win.t_now)
    k_hat, ref = loop_predict(model, win.observed, None, win.t_now)
    np.testing.assert_allclose(pred.paths[0], ref[0][2], atol=1e-9)
    assert get_feature_set("test_shifted_xy").batch is None


@pytest.mark.parametrize("fixture", ["fitted_asnsc", "fitted_casnsc3"])
@pytest.mark.parametrize("heading_prior", [False, True])
def test_numpy_engine_equals_torch_engine(fixture, heading_prior, request, small_dataset):
    """The rollout loop is one code on two namespaces: numpy (few rows on a CPU) and torch
    give the same paths and std (1e-10 m), rows of several pedestrians per entry included,
    and a row whose GP mean is zero keeps its direction on both."""
    from bayes_casnsc.casnsc import batch as B
    from bayes_casnsc.casnsc.rollout import rollout_entries

    model = request.getfixturevalue(fixture)
    wins = decision_windows(small_dataset, 6)
    fs = get_feature_set(model.feature_set)
    obs = B.observe([w.observed for w in wins], fs, small_dataset.scene,
                    [w.t_now for w in wins], dt=model.dt, obs_s=model.obs_s,
                    min_speed=model.min_speed, dtype=torch.float64, device="cpu")
    bank = model.gp_bank()
    ent = bank.subset([0, 1, bank.G - 1])
    ped = np.array([[0, 1], [2, 3], [4, 5]])
    kw = dict(dtype=torch.float64)
    start = torch.as_tensor(obs.start[ped], **kw)
    speed = torch.as_tensor(obs.speed[ped], **kw)
    program = fs.batch_program(small_dataset.scene, obs.t_now, torch.float64, "cpu")
    args = (ent, program, torch.as_tensor(obs.xy[:, -1][ped], **kw), torch.as_tensor(ped),
            speed, start, 50, model.dt)
    with torch.inference_mode():
        out = {e: rollout_entries(*args, heading_prior=heading_prior, engine=e)
               for e in ("torch", "numpy", "auto")}
    for e in ("numpy", "auto"):
        assert out[e][0].dtype == torch.float64 and out[e][0].shape == (3, 2, 50, 2)
        np.testing.assert_allclose(out[e][0].numpy(), out["torch"][0].numpy(), atol=1e-10)
        np.testing.assert_allclose(out[e][1].numpy(), out["torch"][1].numpy(), atol=1e-10)
    # far from every training point the mean is 0: without the prior the direction is kept
    far = torch.full((3, 2, 2), 1e4, **kw)
    with torch.inference_mode():
        for e in ("torch", "numpy"):
            paths, _ = rollout_entries(ent, program, far, torch.as_tensor(ped), speed, start,
                                       3, model.dt, engine=e)
            steps = paths.diff(dim=2)  # (3, 2, 2, 2)
            np.testing.assert_allclose(
                steps.numpy(), (start * (speed * model.dt)[..., None])[:, :, None]
                .expand(3, 2, 2, 2).numpy(), atol=1e-9)


def test_numpy_engine_in_float32_on_entries_read_in_place(fitted_casnsc3, small_dataset):
    """A float32 bank's rollout stays float32 on numpy (a float ``dt`` promotes nothing) and
    agrees with the torch engine; entries that read the bank's C in place included."""
    from bayes_casnsc.casnsc import batch as B
    from bayes_casnsc.casnsc.rollout import rollout_entries

    model = fitted_casnsc3
    wins = decision_windows(small_dataset, 2)
    fs = get_feature_set(model.feature_set)
    kw = dict(dtype=torch.float32)
    obs = B.observe([w.observed for w in wins], fs, small_dataset.scene,
                    [w.t_now for w in wins], dt=model.dt, obs_s=model.obs_s,
                    min_speed=model.min_speed, **kw, device="cpu")
    bank = model.gp_bank(torch.float32)
    ped = np.array([[0], [1]])
    args = (bank.subset([0, bank.G - 1], gather=False),
            fs.batch_program(small_dataset.scene, obs.t_now, torch.float32, "cpu"),
            torch.as_tensor(obs.xy[:, -1][ped], **kw), torch.as_tensor(ped),
            torch.as_tensor(obs.speed[ped], **kw), torch.as_tensor(obs.start[ped], **kw), 50,
            np.float64(model.dt))
    with torch.inference_mode():
        num = rollout_entries(*args, heading_prior=True, engine="numpy")
        ref = rollout_entries(*args, heading_prior=True, engine="torch")
    assert num[0].dtype == torch.float32 and num[1].dtype == torch.float32
    np.testing.assert_allclose(num[0].numpy(), ref[0].numpy(), atol=1e-3)
    np.testing.assert_allclose(num[1].numpy(), ref[1].numpy(), atol=1e-3)


def test_rollout_engine_choice(fitted_casnsc3, small_dataset):
    from bayes_casnsc.casnsc.rollout import NUMPY_MAX_ROWS, rollout_entries, uses_numpy

    fs = get_feature_set("casnsc3")
    program = fs.batch_program(small_dataset.scene, np.array([1.0]), torch.float64, "cpu")
    cpu = torch.device("cpu")
    assert uses_numpy(program, NUMPY_MAX_ROWS, cpu)
    assert not uses_numpy(program, NUMPY_MAX_ROWS + 1, cpu)
    assert not uses_numpy(program, 1, torch.device("cuda"))
    assert not uses_numpy(lambda xy, ped: (xy, None), 1, cpu)  # a custom torch-only program
    ent = fitted_casnsc3.gp_bank().subset([0])
    one = torch.zeros(1, 1, 2, dtype=torch.float64)
    ped = torch.zeros(1, 1, dtype=torch.long)
    with pytest.raises(ValueError, match="array-generic"):
        rollout_entries(ent, lambda xy, p: (xy, None), one, ped, one[..., 0], one, 2, 0.1,
                        engine="numpy")
    with pytest.raises(ValueError, match="engine must be"):
        rollout_entries(ent, program, one, ped, one[..., 0], one, 2, 0.1, engine="jax")


def test_entry_layout():
    gp = np.array([3, 1, 3, 3, 1, 7])
    entry_gp, slot = entry_layout(gp, max_rows=2)
    assert entry_gp.tolist() == [1, 3, 3, 7]
    # rows of each GP in row order, cut into entries of two, padded with -1
    assert slot.tolist() == [[1, 4], [0, 2], [3, -1], [5, -1]]
    assert np.array_equal(entry_layout(gp)[1], slot)  # default c = ceil(6 / 3 GPs) = 2
    assert entry_layout(gp, max_rows=5)[1].tolist() == [[1, 4, -1, -1, -1],
                                                        [0, 2, 3, -1, -1], [5] + [-1] * 4]
    covered = sorted(int(r) for r in slot.ravel() if r >= 0)
    assert covered == list(range(6))
    for g, rows in zip(entry_gp, slot):
        assert all(gp[r] == g for r in rows if r >= 0)


def test_predict_batch_bad_input(fitted_casnsc3, small_dataset):
    win = decision_windows(small_dataset, 1)[0]
    with pytest.raises(TypeError, match="sequence of Tracks"):
        fitted_casnsc3.predict_batch(win.observed, small_dataset.scene)
    with pytest.raises(ValueError, match="at least one"):
        fitted_casnsc3.predict_batch([], small_dataset.scene)
    with pytest.raises(ValueError, match="t_now"):
        fitted_casnsc3.predict_batch([win.observed] * 2, small_dataset.scene, [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="needs a scene"):
        fitted_casnsc3.predict_batch([win.observed], None)
    short = Track("s", win.observed.t[:5], win.observed.xy[:5])
    with pytest.raises(ValueError, match="observation window"):
        fitted_casnsc3.predict_batch([short], small_dataset.scene)
