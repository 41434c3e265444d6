import numpy as np
import pytest
from helpers import decision_windows
from reference import rollout

from bayes_casnsc import CASNSC, NotFittedError, Track
from bayes_casnsc.dictionary.segmentation import runs
from bayes_casnsc.evaluation.metrics import modified_hausdorff
from bayes_casnsc.kinematics import unit_velocity


def decision_window(track):
    return track.window(track.info["decision_time"])


def test_fitted_state(fitted_asnsc, small_dataset):
    m = fitted_asnsc
    K = m.atoms_.shape[0]
    assert K == 12
    assert m.codes_.shape == (len(small_dataset.train), K)
    assert m.transitions_.shape == (K, K)
    # T[i, i] counts the tracks that use atom i
    used = np.zeros(K, int)
    for lab in m.labels_:
        used[np.unique(lab)] += 1
    np.testing.assert_array_equal(np.diag(m.transitions_), used)
    # every observed transition and every used atom has a GP pattern
    for i, j in zip(*np.nonzero(m.transitions_)):
        assert (int(i), int(j)) in m.gps_
    assert m.ends_.sum() == len(small_dataset.train)


def test_prediction_set_shapes_and_weights(fitted_asnsc, small_dataset):
    win = decision_window(small_dataset.test[0])
    pred = fitted_asnsc.predict(win.observed, small_dataset.scene, win.t_now)
    J = pred.n_candidates
    assert pred.paths.shape == (J, 50, 2) and pred.std.shape == (J, 50)
    assert pred.weights.sum() == pytest.approx(1.0)
    assert set(pred.atoms.tolist()) == set(fitted_asnsc.candidates(pred.source_atom))
    assert pred.source_posterior.sum() == pytest.approx(1.0)
    assert pred.source_atom == int(np.argmax(pred.source_posterior))
    assert np.all(np.diff(pred.std, axis=1) >= 0)  # positional uncertainty grows
    np.testing.assert_allclose(pred.p0, win.observed.xy[-1])


def test_gp_rollouts_follow_their_training_routes(fitted_asnsc, small_dataset):
    """Roll each transition pattern out from the start of a training track that realises it:
    the 5 s path must trace the track it was trained on (shape by MHD, speed from the track)."""
    m = fitted_asnsc
    errs = []
    for tr, lab in zip(small_dataset.train, m.labels_):
        rs = runs(lab)
        if len(rs) < 2:
            continue
        (a, s0, _), (b, _, _) = rs[0], rs[1]
        u, speed, moving = unit_velocity(tr.xy, m.dt)
        start = s0 + 5
        if start + 50 >= len(tr) or not moving[start:start + 50].all():
            continue
        path, _ = rollout(m, m.gps_[(a, b)], tr.xy[start], float(speed[start:start + 50].mean()),
                          float(tr.t[start]), small_dataset.scene, u[start])
        errs.append(float(modified_hausdorff(path, tr.xy[start + 1:start + 51])))
    assert len(errs) >= 10
    assert np.median(errs) < 0.5, errs


def test_save_load_round_trip(fitted_asnsc, small_dataset, tmp_path):
    path = fitted_asnsc.save(tmp_path / "m.pt")
    loaded = CASNSC.load(path)
    for tr in list(small_dataset.test)[:3]:
        win = decision_window(tr)
        a = fitted_asnsc.predict(win.observed, small_dataset.scene, win.t_now)
        b = loaded.predict(win.observed, small_dataset.scene, win.t_now)
        np.testing.assert_array_equal(a.paths, b.paths)
        np.testing.assert_array_equal(a.weights, b.weights)
        np.testing.assert_array_equal(a.std, b.std)


def test_load_rejects_other_files(tmp_path):
    p = tmp_path / "x.pt"
    p.write_text("not a model")
    with pytest.raises(ValueError, match="not a bayes_casnsc model"):
        CASNSC.load(p)
    import torch

    torch.save({"format": "something else"}, tmp_path / "y.pt")
    with pytest.raises(ValueError, match="not a bayes_casnsc model"):
        CASNSC.load(tmp_path / "y.pt")
    with pytest.raises(FileNotFoundError):
        CASNSC.load(tmp_path / "missing.pt")


def test_input_errors(fitted_asnsc, small_dataset):
    with pytest.raises(NotFittedError, match="not fitted"):
        CASNSC().predict(small_dataset.test[0])
    with pytest.raises(ValueError, match="unknown feature set 'nope'"):
        CASNSC(feature_set="nope").fit(small_dataset.train)
    with pytest.raises(ValueError, match="empty"):
        CASNSC().fit([])
    with pytest.raises(TypeError, match="n_atoms"):
        CASNSC(n_atoms=2.5).fit(small_dataset.train)
    with pytest.raises(ValueError, match="exceeds the number of training tracks"):
        CASNSC(n_atoms=50).fit(list(small_dataset.train)[:10])
    with pytest.raises(ValueError, match="needs a scene"):
        CASNSC(feature_set="casnsc3").fit(small_dataset.train)
    short = Track("s", np.arange(10) * 0.1, np.zeros((10, 2)))
    with pytest.raises(ValueError, match="observation window of 2.5 s needs 26"):
        fitted_asnsc.predict(short)
    with pytest.raises(TypeError, match="observed must be a Track"):
        fitted_asnsc.predict(np.zeros((30, 2)))
    with pytest.raises(ValueError, match="training tracks are shorter than 30 samples"):
        CASNSC().fit([short])


def test_source_log_likelihoods_match_the_prediction(fitted_asnsc, small_dataset):
    win = decision_window(small_dataset.test[1])
    ll = fitted_asnsc.source_log_likelihoods(win.observed, small_dataset.scene)
    pred = fitted_asnsc.predict(win.observed, small_dataset.scene, win.t_now)
    assert int(np.argmax(ll)) == pred.source_atom
    post = np.exp(ll - ll.max())
    np.testing.assert_allclose(post / post.sum(), pred.source_posterior)


@pytest.mark.parametrize("model", ["fitted_casnsc3", "fitted_bcasnsc3"])
def test_pattern_paths_are_the_predictions_paths(model, small_dataset, request):
    # the behaviour labels read the held-out candidates' paths without their weights and
    # spreads: the same paths as predict_batch's pattern candidates, bit for bit, in order
    m = request.getfixturevalue(model)
    wins = decision_windows(small_dataset, 20)
    obs, tn = [w.observed for w in wins], [w.t_now for w in wins]
    b = m.predict_batch(obs, small_dataset.scene, tn)
    got = m.predictor().pattern_paths(obs, small_dataset.scene, tn)
    assert len(got) == len(wins) > 5
    nb = len(m._plan.behaviours)  # the behaviours' candidates come first
    assert nb == (2 if model == "fitted_bcasnsc3" else 0)
    for r, p in enumerate(got):
        np.testing.assert_array_equal(p, b.paths[r, nb:].numpy()[b.mask[r, nb:].numpy()])
