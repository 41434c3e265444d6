"""Keep going, waiting and turning: rollouts, labels and the behaviour categorical."""

import numpy as np
import pytest

from bayes_casnsc.behaviours import (
    BEHAVIOUR_ATOMS,
    BehaviourModel,
    behaviour_labels,
    fit_wait_profile,
    keep_paths,
    residual_std,
    training_windows,
    wait_paths,
    window_features,
)
from bayes_casnsc.behaviours.rollouts import (
    TAU_GRID,
    TURN_ANGLE_GRID,
    TURN_TAU_GRID,
    fit_turn_profile,
    turn_paths,
)
from bayes_casnsc.casnsc.params import behaviour_context
from bayes_casnsc.data.tracks import Track, TrackSet
from bayes_casnsc.exceptions import DataError, NotFittedError, ParameterError
from bayes_casnsc.features import get_feature_set
from bayes_casnsc.transitions import TransitionModelConfig

DT = 0.1
FAST = TransitionModelConfig(svi_steps=300, num_samples=200)


def _walker(i, kind, rng, theta=0.0, shift=(0.0, 0.0)):
    """A 14 s track: ``straight`` at 1.3 m/s, ``stop`` (4 s walking, then an exponential
    stop, tau 0.8 s, and standing) or ``turn`` (a 90 deg left turn after 5 s)."""
    t = DT * np.arange(141)
    speed = 1.3
    if kind == "straight":
        s = speed * t
        xy = np.stack([s, np.zeros_like(s)], 1)
    elif kind == "stop":
        t0, tau = 4.0, 0.8
        s = np.where(t < t0, speed * t, speed * t0 + speed * tau * (1 - np.exp(-(t - t0) / tau)))
        xy = np.stack([s, np.zeros_like(s)], 1)
    else:
        t0 = 5.0
        s = speed * t
        xy = np.where((t < t0)[:, None], np.stack([s, np.zeros_like(s)], 1),
                      np.stack([np.full_like(s, speed * t0), s - speed * t0], 1))
    xy = xy + rng.normal(0, 0.01, xy.shape)
    c, sn = np.cos(theta), np.sin(theta)
    xy = xy @ np.array([[c, sn], [-sn, c]]) + np.asarray(shift)
    return Track(f"{kind}{i}", t, xy)


def _tracks(n=8, seed=0, **kw):
    rng = np.random.default_rng(seed)
    return TrackSet([_walker(i, k, rng, **kw) for i in range(n)
                     for k in ("straight", "stop", "turn")])


def test_rollouts_have_known_shapes():
    p0 = np.array([[1.0, 2.0]])
    v = np.array([[1.0, 0.5]])
    keep = keep_paths(p0, v, 50, DT)
    np.testing.assert_allclose(keep[0, -1], p0[0] + 5.0 * v[0])
    wait = wait_paths(p0, v, 50, DT, tau=0.5)
    # the stop lies |v| tau ahead, reached within a few tau
    np.testing.assert_allclose(wait[0, -1], p0[0] + 0.5 * v[0], atol=1e-4)
    assert np.all(np.diff(np.linalg.norm(wait[0] - p0[0], axis=1)) >= 0)


def test_wait_profile_recovers_the_decay_time_and_residual_std_the_noise():
    rng = np.random.default_rng(3)
    N, H, tau = 400, 50, 0.8
    p0 = rng.normal(0, 5, (N, 2))
    ang = rng.uniform(0, 2 * np.pi, N)
    v = 1.2 * np.stack([np.cos(ang), np.sin(ang)], 1)
    fut = wait_paths(p0, v, H, DT, tau) + rng.normal(0, 0.2, (N, H, 2))
    prof = fit_wait_profile(p0, v, fut, DT, fallback_std=np.full(H, 9.0))
    grid = np.array(TAU_GRID)
    assert abs(prof.tau - tau) <= np.max(np.diff(grid)[grid[1:] > tau][:1]) + 1e-9
    np.testing.assert_allclose(prof.std, 0.2, rtol=0.15)
    assert prof.n_tau == N
    # too few windows: the fallbacks
    few = fit_wait_profile(p0[:2], v[:2], fut[:2], DT, fallback_std=np.full(H, 0.7))
    assert few.tau == 1.0 and np.allclose(few.std, 0.7)
    np.testing.assert_allclose(residual_std(fut[:1], fut[:1]), 0.05)  # one window: the floor


def test_turn_rollouts_keep_the_speed_and_turn_by_the_angle():
    p0, v = np.array([[1.0, 2.0]]), np.array([[0.0, 1.5]])
    left = turn_paths(p0, v, 50, DT, 90.0, 0.3)
    right = turn_paths(p0, v, 50, DT, -90.0, 0.3)
    steps = np.linalg.norm(np.diff(np.r_[p0, left[0]], axis=0), axis=1)
    np.testing.assert_allclose(steps, 1.5 * DT, rtol=1e-12)  # constant speed
    # heading north, a left turn ends heading west, a right turn east (mirror images)
    d = left[0, -1] - left[0, -2]
    np.testing.assert_allclose(d / np.linalg.norm(d), [-1.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(right[0, :, 0] - 1.0, -(left[0, :, 0] - 1.0), atol=1e-12)
    np.testing.assert_allclose(right[0, :, 1], left[0, :, 1], atol=1e-12)
    # no turn is keeping on
    np.testing.assert_allclose(turn_paths(p0, v, 50, DT, 0.0, 1.0), keep_paths(p0, v, 50, DT))


def test_turn_profile_recovers_the_angle_and_time_constant():
    rng = np.random.default_rng(4)
    N, H, angle, tau = 300, 50, 75.0, TURN_TAU_GRID[7]  # on the grid
    p0 = rng.normal(0, 5, (N, 2))
    ang = rng.uniform(0, 2 * np.pi, N)
    v = 1.3 * np.stack([np.cos(ang), np.sin(ang)], 1)
    sign = np.where(rng.uniform(size=N) < 0.5, 1.0, -1.0)
    fut = np.stack([turn_paths(p0[i:i + 1], v[i:i + 1], H, DT, sign[i] * angle, tau)[0]
                    for i in range(N)]) + rng.normal(0, 0.1, (N, H, 2))
    prof = fit_turn_profile(p0, v, fut, DT, fallback_std=np.full(H, 9.0))
    assert prof.angle_deg == angle and prof.n_fit == N
    assert prof.tau == tau
    np.testing.assert_allclose(prof.std, 0.1, rtol=0.2)
    few = fit_turn_profile(p0[:2], v[:2], fut[:2], DT, fallback_std=np.full(H, 0.7))
    assert (few.angle_deg, few.tau) == (90.0, 1.0) and np.allclose(few.std, 0.7)
    assert 90.0 in TURN_ANGLE_GRID


def test_turning_walkers_are_labelled_and_predicted_as_turns():
    bm = BehaviourModel(behaviours=("keep", "wait", "left", "right"), config=FAST).fit(
        _tracks(8))
    assert bm.categories_ == ("keep", "wait", "left", "right", "pattern")
    # the simulated walkers turn left only (a few noisy windows end nearer the right turn)
    assert bm.label_counts_["left"] > 4 * bm.label_counts_["right"]
    assert 60.0 <= bm.turn_.angle_deg <= 120.0
    cases = training_windows(_tracks(1, seed=9), 2.5, 5.0, DT)
    xy = np.stack([c.window.observed.xy for c in cases])
    pred = bm.predict(xy, np.zeros(len(xy)))
    np.testing.assert_array_equal(pred.atoms, [-2, -3, -4, -5])
    # the walkers turn left, never right: left is the likelier turn (their observed motion
    # before the turn is that of the straight walkers, so the turn comes from the counts)
    assert pred.proba[:, 2].mean() > 2 * pred.proba[:, 3].mean()
    assert bm.feature_names_[:4] == ("speed", "accel", "turn", "turn_signed")
    # and the fitted turn survives a round trip
    bm2 = BehaviourModel.from_state(bm.to_state())
    assert (bm2.turn_.angle_deg, bm2.turn_.tau) == (bm.turn_.angle_deg, bm.turn_.tau)
    np.testing.assert_allclose(bm2.predict(xy, np.zeros(len(xy))).paths, pred.paths)


def test_the_context_is_chosen_by_the_one_standard_error_rule():
    from bayes_casnsc.behaviours.selection import choose_context

    rng = np.random.default_rng(0)
    tracks = np.repeat(np.arange(20), 10)  # 20 tracks, 10 windows each
    base = rng.normal(-1.0, 0.3, 200)
    # the context helps every track by 0.2 nats: chosen
    c = choose_context([(), ("curbs",)], [base, base + 0.2 + rng.normal(0, 0.01, 200)],
                       tracks)
    assert c.chosen == ("curbs",)
    assert c.scores["curbs"]["log_score"] > c.scores["motion"]["log_score"]
    # a gain below its noise over tracks: the simpler option stays
    noisy = base + 0.01 + np.repeat(rng.normal(0, 0.3, 20), 10)
    assert choose_context([(), ("curbs",)], [base, noisy], tracks).chosen == ()
    # one track: nothing to cross-fit, the first option
    one = choose_context([(), ("curbs",)], [base[:10], base[:10] + 1], tracks[:10])
    assert one.chosen == () and one.scores == {}


def test_labels_follow_the_ground_truth():
    tracks = _tracks(1)
    cases = training_windows(tracks, 2.5, 5.0, DT)
    xy = np.stack([c.window.observed.xy for c in cases])
    from bayes_casnsc.kinematics import chord_velocity

    p0, v = xy[:, -1], chord_velocity(xy, DT)
    paths = np.stack([keep_paths(p0, v, 50, DT), wait_paths(p0, v, 50, DT, 0.8)], 1)
    lab = behaviour_labels(cases, paths)
    by = {}
    for c, y in zip(cases, lab):
        by.setdefault(str(c.track_id)[:-1], []).append(int(y))
    assert set(by["straight"]) == {0}  # keep
    assert 1 in by["stop"] and 0 in by["stop"]  # keep first, then wait as it stops
    assert 2 in by["turn"]  # the turn is neither
    # the label is the metric's correct candidate among the behaviours
    from bayes_casnsc.evaluation.metrics import correct_candidate

    i = int(np.flatnonzero(lab == 1)[0])
    assert correct_candidate(paths[i], np.ones(2), p0[i], cases[i].window.future.xy) == 1
    # keep alone: a window is keep or pattern
    lab_k = behaviour_labels(cases, paths[:, :1])
    assert set(lab_k.tolist()) <= {0, 1}
    assert np.all(lab_k[lab == 2] == 1)


def test_behaviours_first_labels_a_correct_behaviour_before_a_closer_pattern():
    """Against pattern candidates, ``"closest"`` takes the closest correct candidate of all and
    ``"behaviours first"`` a correct behaviour whenever there is one; both give ``pattern``
    where only a pattern heads the right way, and -1 where nothing does."""
    tracks = _tracks(1)
    cases = [c for c in training_windows(tracks, 2.5, 5.0, DT)
             if str(c.track_id).startswith("straight")][:3]
    xy = np.stack([c.window.observed.xy for c in cases])
    from bayes_casnsc.kinematics import chord_velocity

    p0, v = xy[:, -1], chord_velocity(xy, DT)
    fut = np.stack([c.window.future.xy for c in cases])
    keep = keep_paths(p0, v, 50, DT)
    behaviours = np.stack([keep + [0.0, 0.6], keep], 1)  # "keep" 0.6 m off, and a copy
    behaviours[:, 1] = 2 * p0[:, None] - keep  # the second heads backwards: never correct
    exact = [f[None] for f in fut]  # a pattern candidate on the truth itself
    backwards = [(2 * q[None, None] - f[None])[0] for q, f in zip(p0, fut)]
    assert behaviour_labels(cases, behaviours, exact).tolist() == [2, 2, 2]
    assert behaviour_labels(cases, behaviours, exact, "behaviours first").tolist() == [0, 0, 0]
    wrong = behaviours.copy()
    wrong[:, 0] = wrong[:, 1]  # no behaviour heads the right way
    for rule in ("closest", "behaviours first"):
        assert behaviour_labels(cases, wrong, exact, rule).tolist() == [2, 2, 2]
        assert behaviour_labels(cases, wrong, [b[None] for b in backwards],
                                rule).tolist() == [-1, -1, -1]
    with pytest.raises(ValueError, match="rule must be"):
        behaviour_labels(cases, behaviours, exact, "nearest")
    with pytest.raises(ParameterError, match="label_rule"):
        BehaviourModel(label_rule="nearest", config=FAST).fit(tracks)


@pytest.fixture(scope="module")
def fitted_behaviours():
    return BehaviourModel(config=FAST).fit(_tracks(8))


def test_categorical_learns_when_pedestrians_stop(fitted_behaviours):
    bm = fitted_behaviours
    assert bm.categories_ == ("keep", "wait", "pattern")
    assert bm.label_counts_["wait"] > 0 and sum(bm.label_counts_.values()) == bm.n_windows_
    test = _tracks(2, seed=9)
    cases = training_windows(test, 2.5, 5.0, DT)
    xy = np.stack([c.window.observed.xy for c in cases])
    pred = bm.predict(xy, np.array([c.window.t_now for c in cases]))
    np.testing.assert_allclose(pred.proba.sum(1), 1.0)
    np.testing.assert_array_equal(pred.atoms, [BEHAVIOUR_ATOMS["keep"], BEHAVIOUR_ATOMS["wait"]])
    assert pred.paths.shape == (len(cases), 2, 50, 2) and pred.std.shape == (len(cases), 2, 50)
    speed, accel = window_features(xy, np.zeros(len(xy)), DT)[:, :2].T
    slowing = (speed > 0.3) & (accel < -0.2)
    walking = np.array([str(c.track_id).startswith("straight") for c in cases])
    # pedestrians slowing down are likely to stop; walkers at a steady pace keep going (the
    # stop tracks walk like them before they slow down, so not always)
    assert slowing.sum() >= 2
    assert pred.proba[slowing, 1].mean() > 0.5
    assert pred.proba[walking, 0].mean() > 0.5 > pred.proba[walking, 1].mean() + 0.2
    # the wait rollout's decay time is that of the simulated stops
    assert 0.5 < bm.wait_.tau < 1.2


def test_behaviours_follow_a_rigid_motion_of_the_scene(fitted_behaviours):
    a, b = _tracks(1, seed=5), _tracks(1, seed=5, theta=0.7, shift=(30.0, -12.0))
    ca, cb = training_windows(a, 2.5, 5.0, DT), training_windows(b, 2.5, 5.0, DT)
    xa = np.stack([c.window.observed.xy for c in ca])
    xb = np.stack([c.window.observed.xy for c in cb])
    pa = fitted_behaviours.predict(xa, np.zeros(len(xa)))
    pb = fitted_behaviours.predict(xb, np.zeros(len(xb)))
    np.testing.assert_allclose(pa.proba, pb.proba, atol=1e-9)
    c, s = np.cos(0.7), np.sin(0.7)
    moved = pa.paths @ np.array([[c, s], [-s, c]]) + np.array([30.0, -12.0])
    np.testing.assert_allclose(moved, pb.paths, atol=1e-9)


def test_state_roundtrip_and_errors(fitted_behaviours):
    bm = fitted_behaviours
    bm2 = BehaviourModel.from_state(bm.to_state())
    xy = np.stack([c.window.observed.xy for c in training_windows(_tracks(1), 2.5, 5.0, DT)])
    np.testing.assert_allclose(bm2.predict(xy, np.zeros(len(xy))).proba,
                               bm.predict(xy, np.zeros(len(xy))).proba, atol=1e-12)
    with pytest.raises(NotFittedError):
        BehaviourModel().predict(xy, np.zeros(len(xy)))
    with pytest.raises(ParameterError, match="behaviours: unknown 'fly'"):
        BehaviourModel(behaviours=("fly",)).fit(_tracks(1))
    short = TrackSet([Track("s", DT * np.arange(30), np.c_[np.arange(30) * 0.13, np.zeros(30)])])
    with pytest.raises(DataError, match="no training window"):
        BehaviourModel().fit(short)
    with pytest.raises(DataError, match="needs a scene"):
        BehaviourModel(context=("curbs",)).fit(_tracks(1))


def test_paper_rows_have_no_behaviours_and_the_project_model_has_both():
    from bayes_casnsc import CASNSC

    assert CASNSC()._plan.behaviours == () and not CASNSC()._heading_prior
    b = CASNSC(feature_set="casnsc3", transition_model="bayes")
    assert b._plan.behaviours == ("keep", "wait") and b._heading_prior
    cv = CASNSC(prior_mean="constant_velocity", behaviours=("keep",))
    assert cv.method == "ASNSC-CV"
    assert CASNSC(feature_set="casnsc3", prior_mean="constant_velocity",
                  behaviours=("keep",)).method == "CASNSC-3"


def test_asnsc_cv_needs_no_map_and_round_trips(small_dataset, tmp_path):
    from conftest import TEST_FIT

    from bayes_casnsc import CASNSC

    m = CASNSC(prior_mean="constant_velocity", behaviours=("keep",), transition_config=FAST,
               **TEST_FIT).fit(small_dataset.train)  # no scene
    assert m.behaviour_model_.categories_ == ("keep", "pattern")
    assert m.behaviour_model_.feature_names_ == ("speed", "accel", "turn")
    tr = small_dataset.test[0]
    win = tr.window(tr.info["decision_time"])
    pred = m.predict(win.observed, None, win.t_now)
    assert pred.atoms[0] == BEHAVIOUR_ATOMS["keep"] and np.isclose(pred.weights.sum(), 1.0)
    v = (win.observed.xy[-1] - win.observed.xy[-6]) / 0.5
    np.testing.assert_allclose(pred.paths[0, -1], win.observed.xy[-1] + 5.0 * v, atol=1e-9)
    m2 = CASNSC.load(m.save(tmp_path / "cv.pt"))
    np.testing.assert_allclose(m2.predict(win.observed, None, win.t_now).weights, pred.weights,
                               atol=1e-12)
    with pytest.raises(ParameterError, match="behaviours repeats a name"):
        CASNSC(behaviours=("keep", "keep")).fit(small_dataset.train)


@pytest.mark.parametrize("context", ["auto", "select"])
def test_a_selected_behaviour_context_is_fitted_and_saved(small_dataset, tmp_path, context):
    """The default (``"auto"``, also named ``"select"``) chooses the context on the labelled
    windows."""
    from bayes_casnsc import CASNSC

    ds = small_dataset
    m = CASNSC(feature_set="casnsc3", transition_model="bayes", behaviour_context=context,
               n_atoms=8, gp_iters=5, max_points_per_gp=40, dict_max_iter=20,
               transition_config=FAST).fit(ds.train[:50], ds.scene)
    b = m.behaviour_model_
    assert b.context_ in ((), ("signals", "curbs")) and b.select_context
    assert set(b.context_scores_) == {"motion", "signals+curbs"}
    assert b.feature_names_[3:] == (() if not b.context_ else
                                    ("sig_l", "sig_r", "curb_l", "curb_r"))
    m.save(tmp_path / "m.pt")
    m2 = CASNSC.load(tmp_path / "m.pt")
    assert m2.behaviour_model_.context_ == b.context_
    assert m2.behaviour_model_.context_scores_ == b.context_scores_
    with pytest.raises(ParameterError, match="'auto', 'select'"):
        CASNSC(feature_set="casnsc3", transition_model="bayes",
               behaviour_context="pick").fit(ds.train[:10], ds.scene)


def test_behaviour_context_is_a_parameter(small_dataset, tmp_path):
    from conftest import TEST_FIT

    from bayes_casnsc import CASNSC

    kw = dict(prior_mean="constant_velocity", behaviours=("keep",), transition_config=FAST,
              **TEST_FIT)
    m = CASNSC(feature_set="casnsc3", behaviour_context=["signals"], **kw).fit(
        small_dataset.train, small_dataset.scene)
    names = m.behaviour_model_.feature_names_
    assert names[:3] == ("speed", "accel", "turn") and len(names) > 3
    assert not any("curb" in n for n in names)  # the signals only, not the curb distances
    m2 = CASNSC.load(m.save(tmp_path / "ctx.pt"))
    assert m2.behaviour_context == ("signals",)
    assert m2.behaviour_model_.feature_names_ == names
    # "auto" with a scene-free feature set reads no context; a context needs the scene
    assert behaviour_context(CASNSC(**kw).behaviour_context,
                             get_feature_set("asnsc").needs_scene) == ()
    with pytest.raises(ParameterError, match="reads the scene"):
        CASNSC(behaviour_context=("curbs",), **kw).fit(small_dataset.train)
    with pytest.raises(ParameterError, match="no effect"):
        CASNSC(behaviour_context=())._validate_params()  # no behaviours with the counts
    with pytest.raises(ParameterError, match="behaviour_context must be"):
        CASNSC(behaviour_context="none", **kw)._validate_params()


def test_held_out_pattern_candidates_enter_the_labels():
    from bayes_casnsc.kinematics import chord_velocity

    cases = training_windows(_tracks(1), 2.5, 5.0, DT)
    xy = np.stack([c.window.observed.xy for c in cases])
    p0, v = xy[:, -1], chord_velocity(xy, DT)
    paths = np.stack([keep_paths(p0, v, 50, DT), wait_paths(p0, v, 50, DT, 0.8)], 1)
    truth = [c.window.future.xy[None] for c in cases]
    backwards = [(2 * c.window.observed.xy[-1] - c.window.future.xy)[None] for c in cases]
    # a pattern candidate equal to the future is the correct one wherever it moves
    lab = behaviour_labels(cases, paths, truth)
    assert np.all(lab[[not np.allclose(t, t[0, :1]) for t in truth]] >= 0)
    assert np.mean(lab == 2) > 0.3
    # a pattern heading backwards never is: the labels are those of the behaviours, or -1
    # where no behaviour heads the right way either
    lab_b = behaviour_labels(cases, paths, backwards)
    alone = behaviour_labels(cases, paths)
    np.testing.assert_array_equal(lab_b, np.where(alone == 2, -1, alone))
    with pytest.raises(DataError, match="sets of pattern candidates"):
        behaviour_labels(cases, paths, truth[:3])


class _Foreseeing:
    """A :class:`~bayes_casnsc.behaviours.model.PatternPaths` of known answers: the true
    future as the one pattern candidate of the turners, a path 50 m off for the rest."""

    def __init__(self, tracks):
        self.tracks = tracks
        self.asked = 0

    def paths(self, cases):
        self.asked += 1
        return [c.window.future.xy[None] if str(c.track_id).startswith("turn")
                else c.window.future.xy[None] + 50.0 for c in cases]


def test_held_out_patterns_label_the_windows_of_their_tracks():
    """The categorical's windows are those of the held-out object's tracks, labelled against
    its paths (asked once): patterns that foresee every turn take the turners' windows, and
    the label source says so; without the object the behaviours alone label the windows."""
    tracks, label_tracks = _tracks(6), _tracks(4, seed=3)
    held = _Foreseeing(label_tracks)
    bm = BehaviourModel(config=FAST).fit(tracks, held_out=held)
    assert held.asked == 1 and bm.label_source_ == "held-out patterns"
    n_label = len(training_windows(label_tracks, 2.5, 5.0, DT))
    assert bm.n_windows_ + bm.n_unlabelled_ == n_label
    assert bm.label_counts_["pattern"] > 0
    alone = BehaviourModel(config=FAST).fit(tracks)
    assert alone.label_source_ == "behaviours only"
    assert alone.n_windows_ + alone.n_unlabelled_ == len(training_windows(tracks, 2.5, 5.0, DT))


def test_removed_pattern_inputs_are_refused_by_name():
    """The patterns' scores and agreement as inputs of the categorical were measured and
    removed: a model state that reads them is refused, naming the input."""
    bm = BehaviourModel(config=FAST).fit(_tracks(3))
    for gone in ("pattern_scores", "pattern_agreement"):
        state = bm.to_state() | {gone: True}
        with pytest.raises(DataError, match=gone[8:]):
            BehaviourModel.from_state(state)
    back = BehaviourModel.from_state(bm.to_state() | {"pattern_agreement": False})
    assert back.feature_names_ == bm.feature_names_


def test_the_estimator_passes_its_label_rule_on(small_dataset):
    """``behaviour_labels`` reaches the behaviour categorical; "behaviours first" can only move
    labels from ``pattern`` to a behaviour (the same windows, the same held-out candidates).
    Light fits: the two rules are compared with each other."""
    from conftest import LIGHT_FIT

    from bayes_casnsc import CASNSC

    kw = dict(feature_set="casnsc3", transition_model="bayes", **LIGHT_FIT,
              transition_config=TransitionModelConfig(svi_steps=60, num_samples=40))
    default = CASNSC(**kw).fit(small_dataset.train, small_dataset.scene)
    first = CASNSC(**kw, behaviour_labels="behaviours first").fit(small_dataset.train,
                                                                   small_dataset.scene)
    a, b = default.behaviour_model_, first.behaviour_model_
    assert (a.label_rule, b.label_rule) == ("closest", "behaviours first")
    assert b.n_windows_ == a.n_windows_ and b.label_counts_ != a.label_counts_
    assert b.label_counts_["pattern"] < a.label_counts_["pattern"]
    assert b.label_counts_["keep"] + b.label_counts_["wait"] > (
        a.label_counts_["keep"] + a.label_counts_["wait"])
    with pytest.raises(ParameterError, match="behaviour_labels"):
        CASNSC(transition_model="bayes", behaviour_labels="nearest")._validate_params()
    with pytest.raises(ParameterError, match="no effect"):
        CASNSC(behaviour_labels="behaviours first")._validate_params()  # counts: no behaviours

