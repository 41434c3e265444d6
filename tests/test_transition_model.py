"""Bayesian transition model: data rows, shrinkage limit, effect recovery, determinism, errors."""

import numpy as np
import pyro
import pytest
import torch

from bayes_casnsc import NotFittedError, ParameterError
from bayes_casnsc.transitions import (
    BayesianTransitionModel,
    TransitionData,
    TransitionModelConfig,
    plot_context_effect,
    support_from_counts,
    support_from_data,
    transition_context,
    transition_dataset,
)

FAST = dict(svi_steps=500, svi_lr=0.05, num_samples=200)


def simulated(n=400, seed=0, effect=2.0):
    """Rows from known logits.

    Source 0, support (0, 1, 2): logits ``(0, effect * phi_0, -effect * phi_0)``;
    source 3, support (3, 4): logits ``(0, 0.5)``, no context effect; source 5 has a single
    candidate. Features ``phi_0 in {-1, 1}`` and ``phi_1 ~ N(0, 1)`` (irrelevant).
    """
    rng = np.random.default_rng(seed)
    n0, n3 = int(0.7 * n), n - int(0.7 * n) - 10
    phi = np.c_[rng.choice([-1.0, 1.0], size=n), rng.normal(size=n)]
    src = np.r_[np.zeros(n0, int), np.full(n3, 3), np.full(10, 5)]
    tgt = np.empty(n, int)
    eta0 = np.c_[np.zeros(n0), effect * phi[:n0, 0], -effect * phi[:n0, 0]]
    p0 = np.exp(eta0) / np.exp(eta0).sum(1, keepdims=True)
    tgt[:n0] = [rng.choice([0, 1, 2], p=p) for p in p0]
    p3 = np.exp([0.0, 0.5]) / np.exp([0.0, 0.5]).sum()
    tgt[n0:n0 + n3] = rng.choice([3, 4], size=n3, p=p3)
    tgt[n0 + n3:] = 5
    data = TransitionData(src, tgt, phi, ("sig", "noise"))
    support = {0: [0, 1, 2], 3: [3, 4], 5: [5]}
    return data, support


@pytest.fixture(scope="module")
def sim():
    return simulated()


@pytest.fixture(scope="module")
def fitted(sim):
    data, support = sim
    return BayesianTransitionModel(TransitionModelConfig(**FAST)).fit(data, support)


# ---------------------------------------------------------------------------- data
def test_rows_match_segmentation_counts_on_synthetic_pipeline(small_dataset):
    from bayes_casnsc import CASNSC

    ds = small_dataset
    stage = CASNSC(n_atoms=12, dict_max_iter=80).learn_dictionary(ds.train, ds.scene)
    seg = stage.segmentation
    data = transition_dataset(stage.tracks, seg.labels, ds.scene, ("signals", "curbs"))
    K = seg.transitions.shape[0]
    T, ends = data.counts(K)
    off = seg.transitions.copy()
    np.fill_diagonal(off, 0)
    np.testing.assert_array_equal(T, off)
    np.testing.assert_array_equal(ends, seg.ends)
    assert len(data) == off.sum() + len(stage.tracks)
    assert data.feature_names == ("sig_l", "sig_r", "curb_l", "curb_r")
    assert set(np.unique(data.phi[:, :2])) <= {-1.0, 0.0, 1.0}
    assert np.abs(data.phi[:, 2:]).max() <= 2.0
    # phi of each transition row is the context at the last sample of the source run
    i = int(data.track[0])
    tr = stage.tracks[i]
    phi0, _ = transition_context(tr.xy, tr.t, ds.scene, ("signals", "curbs"))
    stop = int(np.flatnonzero(np.diff(seg.labels[i]) != 0)[0]) if data.source[0] != data.target[0] \
        else len(tr) - 1
    np.testing.assert_allclose(data.phi[0], phi0[stop])
    # read 1 s earlier: same rows, context 1 s before the end of the run (10 samples at 0.1 s)
    lead = transition_dataset(stage.tracks, seg.labels, ds.scene, ("signals", "curbs"), lead_s=1.0)
    np.testing.assert_array_equal(lead.source, data.source)
    np.testing.assert_array_equal(lead.target, data.target)
    np.testing.assert_allclose(lead.phi[0], phi0[max(stop - 10, 0)], atol=1e-12)  # first run
    with pytest.raises(ValueError, match="lead_s must be a finite number >= 0, got -1"):
        transition_dataset(stage.tracks, seg.labels, ds.scene, lead_s=-1)
    # the predictor's candidate rule, fitted end to end
    support = support_from_counts(seg.transitions, seg.ends)
    sig = transition_dataset(stage.tracks, seg.labels, ds.scene)
    m = BayesianTransitionModel(TransitionModelConfig(svi_steps=100, num_samples=50)).fit(sig, support)
    for k, js in support.items():
        P = m.predict_proba(k, [[1.0, -1.0], [-1.0, 1.0]])
        assert P.shape == (2, len(js))
        np.testing.assert_allclose(P.sum(1), 1.0)


def test_transition_context_encoding(small_dataset):
    scene = small_dataset.scene
    tr = small_dataset.train[0]
    phi, names = transition_context(tr.xy, tr.t, scene, "signals")
    assert names == ("sig_l", "sig_r") and phi.shape == (len(tr), 2)
    from bayes_casnsc.features import corner_signal_levels

    g = corner_signal_levels(scene, scene.map.nearest_corner(tr.xy), tr.t)
    np.testing.assert_allclose(phi, 2 * g - 1)
    with pytest.raises(ValueError, match="context features: unknown 'speed'"):
        transition_context(tr.xy, tr.t, scene, ("speed",))


def test_transition_data_validation():
    with pytest.raises(ValueError, match="non-finite value nan"):
        TransitionData(np.array([0]), np.array([1]), np.array([[np.nan]]), ("a",))
    with pytest.raises(ValueError, match=r"phi must have shape \(2, 1\)"):
        TransitionData(np.array([0, 0]), np.array([1, 0]), np.zeros((2, 2)), ("a",))
    with pytest.raises(ValueError, match="negative atom index: -1"):
        TransitionData(np.array([-1]), np.array([1]), np.zeros((1, 1)), ("a",))


# ---------------------------------------------------------------------------- model
def test_strong_shrinkage_gives_smoothed_counts(sim):
    data, support = sim
    cfg = TransitionModelConfig(sigma_b=1e-3, tau=1e-3, pooling=False, pseudo_count=0.5, **FAST)
    m = BayesianTransitionModel(cfg).fit(data, support)
    phi = np.array([[-1.0, 0.0], [1.0, 2.0], [0.0, -3.0]])
    for k in support:
        counts = np.array([np.sum((data.source == k) & (data.target == j)) for j in support[k]])
        smoothed = (counts + 0.5) / (counts + 0.5).sum()
        np.testing.assert_allclose(np.exp(m.log_count_proba(k)), smoothed)
        np.testing.assert_allclose(m.predict_proba(k, phi), np.repeat(smoothed[None], 3, 0),
                                   atol=5e-3)


def test_recovers_signal_effect(fitted, sim):
    data, support = sim
    m = fitted
    rows = {(r["source"], r["target"], r["feature"]): r for r in m.w_summary()}
    assert len(rows) == len(m.pairs_) * 2 == (3 + 2) * 2  # the single-candidate source has no w
    assert rows[(0, 1, "sig")]["q05"] > 0 and rows[(0, 1, "sig")]["p_pos"] > 0.99
    assert rows[(0, 2, "sig")]["q95"] < 0
    assert abs(rows[(0, 1, "noise")]["mean"]) < 0.5
    # the pooled scale separates the relevant feature from the noise feature
    tau = m.tau_samples_.mean(0)
    assert tau[0] > 2 * tau[1]
    P = m.predict_proba(0, [[-1.0, 0.0], [1.0, 0.0]])
    truth = np.exp([[0, -2, 2], [0, 2, -2]]) / np.exp([[0, -2, 2], [0, 2, -2]]).sum(1, keepdims=True)
    np.testing.assert_allclose(P, truth, atol=0.08)
    assert P[1, 1] - P[0, 1] > 0.6
    # no true context effect for source 3: a small weight (the sample's own logistic MLE of
    # the log-odds slope is -0.19 +- 0.22, i.e. w = -0.1)
    assert abs(rows[(3, 4, "sig")]["mean"]) < 0.3
    # w sums to zero over each source's candidates (contrast parametrisation)
    assert abs(sum(rows[(0, j, "sig")]["mean"] for j in (0, 1, 2))) < 1e-9
    # a single candidate has probability one
    np.testing.assert_array_equal(m.predict_proba(5, [[1.0, 0.0]]), [[1.0]])
    S = m.predict_proba_samples(0, np.zeros((4, 2)))
    assert S.shape == (200, 4, 3)
    np.testing.assert_allclose(S.sum(-1), 1.0)


def test_seeded_fits_are_identical_and_do_not_leak(sim):
    data, support = sim
    cfg = TransitionModelConfig(svi_steps=60, num_samples=30, seed=3)
    store_before = dict(pyro.get_param_store().items())
    torch.manual_seed(123)
    ref = torch.rand(3)
    torch.manual_seed(123)
    a = BayesianTransitionModel(cfg).fit(data, support)
    np.testing.assert_array_equal(torch.rand(3), ref)  # the caller's RNG stream is untouched
    other, osup = simulated(n=100, seed=5, effect=-1.0)
    BayesianTransitionModel(TransitionModelConfig(svi_steps=40, num_samples=10, seed=9)).fit(other, osup)
    b = BayesianTransitionModel(cfg).fit(data, support)
    torch.testing.assert_close(a.b_samples_, b.b_samples_, rtol=0, atol=0)
    torch.testing.assert_close(a.w_samples_, b.w_samples_, rtol=0, atol=0)
    assert a.losses_ == b.losses_
    assert dict(pyro.get_param_store().items()).keys() == store_before.keys()
    c = BayesianTransitionModel(TransitionModelConfig(svi_steps=60, num_samples=30, seed=4)).fit(
        data, support)
    assert not torch.equal(a.w_samples_, c.w_samples_)


def test_svi_skips_pyros_checks_after_the_first_step_and_gets_the_same_numbers(sim,
                                                                             monkeypatch):
    """Pyro's argument validation runs on the first SVI step only; validating every step
    (the reference: the switch made a no-op) gives bit-identical draws, and the caller's
    validation setting is back after the fit."""
    import contextlib

    from pyro.infer.util import is_validation_enabled

    from bayes_casnsc.transitions import inference
    from bayes_casnsc.transitions.model import pyro_model

    data, support = sim
    cfg = TransitionModelConfig(svi_steps=40, num_samples=20, seed=2, svi_engine="pyro")
    seen = []  # validation on at each call of the model

    def model(*args):
        seen.append(is_validation_enabled())
        return pyro_model(*args)

    monkeypatch.setattr(inference, "pyro_model", model)
    fast = BayesianTransitionModel(cfg).fit(data, support)
    assert is_validation_enabled()
    # the guide's set-up and the first step validated, the other 39 steps not
    assert seen[:2] == [True, True] and seen[2:] == [False] * 39
    monkeypatch.setattr(inference.pyro, "validation_enabled",
                        lambda flag: contextlib.nullcontext())
    ref = BayesianTransitionModel(cfg).fit(data, support)
    torch.testing.assert_close(fast.w_samples_, ref.w_samples_, rtol=0, atol=0)
    assert fast.losses_ == ref.losses_
    assert seen.count(True) == 2 + 41  # the reference validated all of its calls


@pytest.mark.parametrize("engine", ["pyro", "torch"])
def test_a_diverged_svi_fit_is_an_error(sim, monkeypatch, engine):
    """A non-finite ELBO loss (what the unvalidated steps would not stop) fails the fit with
    a message that names the step and the learning rate, on either engine."""
    from bayes_casnsc.transitions import inference

    class Diverging(inference.SVI):
        calls = 0

        def step(self, *args, **kwargs):
            Diverging.calls += 1
            loss = super().step(*args, **kwargs)
            return float("nan") if Diverging.calls == 7 else loss

    calls = []
    inference_log_joint = inference.log_joint

    def log_joint(*args):  # the torch engine's steps 2, 3, ...: NaN at step 7
        calls.append(1)
        out = inference_log_joint(*args)
        return out * float("nan") if len(calls) == 6 else out

    monkeypatch.setattr(inference, "SVI", Diverging)
    monkeypatch.setattr(inference, "log_joint", log_joint)
    data, support = sim
    cfg = TransitionModelConfig(svi_steps=20, num_samples=10, svi_engine=engine)
    with pytest.raises(FloatingPointError, match="step 7 of 20.*svi_lr"):
        BayesianTransitionModel(cfg).fit(data, support)
    assert (Diverging.calls, len(calls)) == ((20, 0) if engine == "pyro" else (1, 19))


@pytest.mark.parametrize("pooling", [True, False])
def test_the_torch_engine_gives_pyros_draws(sim, pooling):
    """The SVI steps and guide draws written in torch (the default for the normal guide)
    against Pyro's SVI.step and Predictive: the same losses, draws and predictions to 1e-10
    (on this machine they are bit-identical), on sources with three, two and one
    candidates, with and without the pooled scales."""
    data, support = sim
    fits = {e: BayesianTransitionModel(TransitionModelConfig(
        svi_steps=150, num_samples=60, seed=4, pooling=pooling, svi_engine=e)).fit(
            data, support) for e in ("pyro", "torch", "auto")}
    ref = fits["pyro"]
    for eng in ("torch", "auto"):
        got = fits[eng]
        for name in ("b_samples_", "w_samples_", "tau_samples_"):
            a, b = getattr(ref, name), getattr(got, name)
            assert (a is None) == (b is None) == (not pooling and name == "tau_samples_")
            if a is not None:
                torch.testing.assert_close(b, a, rtol=0, atol=1e-10)
        np.testing.assert_allclose(got.losses_, ref.losses_, rtol=1e-12, atol=1e-10)
        np.testing.assert_allclose(got.predict_proba(0, [[1.0, 0.3], [-1.0, 0.0]]),
                                   ref.predict_proba(0, [[1.0, 0.3], [-1.0, 0.0]]),
                                   rtol=0, atol=1e-10)
    assert len(ref.losses_) == 150 and ref.b_samples_.shape == (60, 5)


def test_the_torch_engine_is_for_the_normal_guide():
    with pytest.raises(ParameterError, match="svi_engine='torch' is written for the normal"):
        TransitionModelConfig(guide="mvn", svi_engine="torch")
    with pytest.raises(ParameterError, match="svi_engine must be one of"):
        TransitionModelConfig(svi_engine="jax")
    assert TransitionModelConfig(guide="lowrank").svi_engine == "auto"  # runs on Pyro


def test_nuts_and_lowrank_paths_run_on_a_tiny_problem():
    data, support = simulated(n=60, seed=2)
    cfg = TransitionModelConfig(inference="nuts", nuts_warmup=40, nuts_samples=40, seed=1)
    m = BayesianTransitionModel(cfg).fit(data, support)
    assert m.w_samples_.shape == (40, 5, 2)
    assert set(m.diagnostics_) >= {"z", "zeta", "tau_f", "divergences"}
    assert m.diagnostics_["z"]["ess_min"] > 0
    np.testing.assert_allclose(m.predict_proba(0, [[1.0, 0.0]]).sum(), 1.0)
    low = BayesianTransitionModel(TransitionModelConfig(guide="lowrank", svi_steps=50,
                                                        num_samples=20)).fit(data, support)
    assert low.b_samples_.shape == (20, 5)


def test_unsupported_rows_and_default_support(sim):
    data, support = sim
    small = {0: [1, 2], 3: [3, 4], 5: [5]}
    with pytest.raises(ValueError, match="transition 0 -> 0 is outside support"):
        BayesianTransitionModel(TransitionModelConfig(svi_steps=5, num_samples=5)).fit(data, small)
    m = BayesianTransitionModel(TransitionModelConfig(svi_steps=5, num_samples=5)).fit(
        data, small, unsupported="drop")
    assert m.n_dropped_ == int(np.sum((data.source == 0) & (data.target == 0)))
    assert m.n_rows_ + m.n_dropped_ == len(data)
    assert support_from_data(data) == support
    with pytest.raises(ValueError, match="source atom 3 is not in the support"):
        BayesianTransitionModel(TransitionModelConfig(svi_steps=5, num_samples=5)).fit(
            data, {0: [0, 1, 2], 5: [5]})


def test_bad_inputs(fitted):
    with pytest.raises(NotFittedError, match="call fit"):
        BayesianTransitionModel().predict_proba(0, [[0.0, 0.0]])
    with pytest.raises(ValueError, match="unknown source atom 7"):
        fitted.predict_proba(7, [[0.0, 0.0]])
    with pytest.raises(ValueError, match=r"phi must have shape \(m, 2\).*got \(1, 3\)"):
        fitted.predict_proba(0, [[0.0, 0.0, 1.0]])
    with pytest.raises(ValueError, match="non-finite value nan"):
        fitted.predict_proba(0, [[0.0, np.nan]])
    with pytest.raises(ValueError, match=r"inference must be one of \('svi', 'nuts'\), got 'mcmc'"):
        TransitionModelConfig(inference="mcmc")
    with pytest.raises(ValueError, match="tau must be > 0, got -1"):
        TransitionModelConfig(tau=-1)
    with pytest.raises(ValueError, match="svi_steps must be .*>= 1"):
        TransitionModelConfig(svi_steps=0)
    with pytest.raises(TypeError, match="TransitionData"):
        BayesianTransitionModel().fit({"source": [0]}, {0: [0]})


def test_summaries_and_plot(fitted):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    md = fitted.summary_markdown(only_credible=True)
    assert md.startswith("| source | target |") and "| 0 | 1 |" in md and "tau_f" in md
    table = fitted.summary_markdown(max_rows=2).split("Pooled")[0]
    assert table.count("| sig |") == 2 and "noise" not in table
    ax = plot_context_effect(fitted, 0, "sig", values=[-1, 0, 1], link={"noise": 0.0})
    assert len(ax.get_lines()) == 2 * 3  # a curve and a count line per candidate
    plt.close(ax.figure)
    with pytest.raises(ValueError, match="unknown feature 'speed'"):
        plot_context_effect(fitted, 0, "speed")


def test_state_round_trip(fitted, tmp_path):
    path = tmp_path / "tm.pt"
    torch.save(fitted.to_state(), path)
    back = BayesianTransitionModel.from_state(torch.load(path, weights_only=True))
    phi = np.array([[1.0, 0.3], [-1.0, 0.0]])
    for k in fitted.support_:
        np.testing.assert_array_equal(back.predict_proba(k, phi), fitted.predict_proba(k, phi))
        np.testing.assert_array_equal(back.log_count_proba(k), fitted.log_count_proba(k))
    assert back.w_summary() == fitted.w_summary()
    assert back.config == fitted.config


def _informative_rows(n=240, seed=0):
    rng = np.random.default_rng(seed)
    phi = rng.normal(size=(n, 2))
    src = rng.integers(0, 2, n)
    tgt = np.where(src == 0, np.where(phi[:, 0] > 0, 1, 2), np.where(rng.random(n) < 0.5, 1, 3))
    return TransitionData(source=src, target=tgt, phi=phi, feature_names=("a", "b"))


def test_inference_data_has_named_dims_and_the_pointwise_likelihood():
    az = pytest.importorskip("arviz")
    cfg = TransitionModelConfig(svi_steps=300, num_samples=100)
    m = BayesianTransitionModel(cfg).fit(_informative_rows())
    idata = m.to_inference_data()
    post = idata.posterior
    assert post["w"].dims == ("chain", "draw", "pair", "feature")
    assert list(post["feature"].values) == ["a", "b"]
    assert list(post["pair"].values) == [f"{k}->{j}" for k, j in m.pairs_]
    assert list(post["source"].values) == [k for k, _ in m.pairs_]
    np.testing.assert_allclose(post["b"].values[0], m.b_samples_.numpy())
    # the pointwise log likelihood is the log of each draw's predictive of the row's target
    ll = idata.log_likelihood["y"].values[0]  # (S, N)
    rows, y, phi = m.train_rows_
    k0 = m.layout_.multi[int(rows[0])]
    p = m.predict_proba_samples(k0, phi[:1])[:, 0, int(y[0])]
    np.testing.assert_allclose(ll[:, 0], np.log(p), atol=1e-9)
    assert np.isfinite(az.loo(idata).elpd_loo)
    # persisted with the model
    m2 = BayesianTransitionModel.from_state(m.to_state())
    np.testing.assert_allclose(m2.pointwise_log_likelihood(), m.pointwise_log_likelihood())


def test_compare_models_prefers_the_informative_feature():
    pytest.importorskip("arviz")
    from bayes_casnsc.transitions import compare_models, counts_only

    cfg = TransitionModelConfig(svi_steps=300, num_samples=100)
    data = _informative_rows()
    models = {"context": BayesianTransitionModel(cfg).fit(data),
              "counts": BayesianTransitionModel(cfg).fit(counts_only(data))}
    table = compare_models(models)
    assert list(table.index) == ["context", "counts"]
    assert table.loc["counts", "elpd_diff"] > 10
    with pytest.raises(ValueError, match="at least two"):
        compare_models({"context": models["context"]})
