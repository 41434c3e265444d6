"""The CASNSC estimator: dictionary, transition counts, GP motion patterns, prediction.

Habibi, Jaipuria & How, "Context-Aware Pedestrian Motion Prediction In Urban
Intersections" (Algorithm 1), extending Chen, Liu & How, "Augmented dictionary learning for
motion prediction" (ICRA 2016). ``feature_set="asnsc"`` is ASNSC; the context feature sets
give CASNSC-1/2/3. Only the GP transition models see the feature set.

Prediction (Algorithm 1, lines 11-13)
-------------------------------------
1. features ``X'`` and unit velocities ``v'`` of the observed track (moving samples);
2. ``log P(t' | GP^uni_k)`` for every unitary pattern (eq. 3); ``k_hat`` is the argmax and
   ``softmax_k log P`` is kept as ``source_posterior``;
3. candidates ``j`` with ``T[k_hat, j] > 0`` (``j != k_hat``), plus "stay on ``k_hat``" when
   some training track ended on ``k_hat`` (or when there is no other candidate);
4. each candidate rolls out ``horizon_s`` from the last observed position at the observed mean
   speed: ``p_{t+1} = p_t + speed dt mu(X_t) / |mu(X_t)|`` with features recomputed at each new
   position (signals at the prediction time), and positional variance growing by
   ``(speed dt)^2 * mean(sigma_x^2 + sigma_n,x^2, sigma_y^2 + sigma_n,y^2)`` per step, the GP's
   predictive velocity variance including the noise that models heading wander (DPGP's
   ``sparseGP_trajPredict`` adds ``dt^2 var`` per step);
5. weights ``w_j ∝ pi_j P(t' | GP_{k_hat j})`` with ``pi_j`` the transition-count prior
   (``T[k_hat, j]``, or ``ends[k_hat]`` for staying), normalised to sum to 1.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..data.tracks import DEFAULT_DT, DEFAULT_FUTURE_S, DEFAULT_OBS_S, Track, TrackSet, as_trackset
from ..exceptions import NotFittedError
from ..dictionary.sparse_coding import DictionaryConfig, SparseDictionary
from ..features import get_feature_set
from ..dictionary.grid import GridSpec, encode_tracks
from ..kinematics import unit_velocity
from ..patterns.gp import GPConfig, GPPosterior, fit_motion_gps
from ..prediction import PredictionSet
from ..rollout import BatchPrediction, GPBank, entry_layout, rollout_entries
from ..scene.scene import Scene
from ..dictionary.segmentation import Segmentation, runs, segment_tracks

__all__ = ["CASNSC", "NotFittedError"]

MODEL_FORMAT = "bayes_casnsc.model/1"

_METHOD_NAMES = {"asnsc": "ASNSC", "casnsc1": "CASNSC-1", "casnsc2": "CASNSC-2",
                 "casnsc3": "CASNSC-3"}


def _to_frame(R: np.ndarray | None, u: np.ndarray) -> np.ndarray:
    """Velocities ``u : (n, 2)`` in the frames ``R : (n, 2, 2)`` (unchanged when None)."""
    return u if R is None else np.einsum("nij,nj->ni", R, u)


def _check_number(name: str, value: Any, lo: float = 0.0, integer: bool = False,
                  strict: bool = True) -> None:
    ok_type = (isinstance(value, (int, np.integer)) if integer
               else isinstance(value, (int, float, np.integer, np.floating)))
    if isinstance(value, bool) or not ok_type:
        kind = "an integer" if integer else "a number"
        raise TypeError(f"{name} must be {kind}, got {value!r}")
    if not np.isfinite(value) or (value <= lo if strict else value < lo):
        raise ValueError(f"{name} must be {'>' if strict else '>='} {lo}, got {value!r}")


class CASNSC:
    """ASNSC / CASNSC motion predictor (scikit-learn style estimator).

    Parameters
    ----------
    feature_set : str, transition features: ``"asnsc"`` or a registered name
    n_atoms : int, dictionary size K
    lam : float, L1 weight of the sparse coding
    cell_size : float, grid cell width w in metres
    activeness : float, activeness value alpha of a visited cell
    min_segment : int, shortest atom run kept by the segmentation (samples)
    max_points_per_gp : int, cap on training points per GP
    gp_iters : int, Adam steps per GP fit
    dt, obs_s, horizon_s : float, sampling step, observation and prediction horizons (s)
    min_speed : float, samples slower than this carry no heading (m/s)
    count_prior : bool, multiply the GP likelihood by the transition-count prior
    dict_max_iter : int, outer iterations of dictionary learning
    init_pieces : int, the dictionary is seeded (k-means++) from the encodings of every
        training track cut into this many equal pieces; ``1`` seeds from whole tracks
    transition_model : ``"counts"`` (the paper: weights ``T[k_hat, j] x GP likelihood``) or
        ``"bayes"`` (B-CASNSC: the Pyro posterior predictive ``p(j | k_hat, c)`` of
        :class:`~bayes_casnsc.transition_model.BayesianTransitionModel` times the GP
        likelihood raised to a temperature ``beta``)
    transition_features : context groups of the Bayesian model (``("signals",)``,
        ``("signals", "curbs")``, see :func:`~bayes_casnsc.transition_model.transition_context`)
    transition_config : TransitionModelConfig or None (its defaults; SVI), Bayesian model only
    temper : bool, fit ``beta`` on an inner split of the training tracks (Bayesian model
        only; otherwise ``beta = 1``), see :meth:`_fit_temperature`
    marginalize_source : bool, Bayesian model only: roll out the candidates of up to three
        source atoms weighted by their tempered posterior instead of the argmax ``k_hat``
        (see :meth:`_source_sets`)
    seed : int
    progress : bool, show tqdm progress bars while fitting

    Attributes (after :meth:`fit`)
    ------------------------------
    grid_ : GridSpec
    atoms_ : (K, 3G) tensor
    codes_ : (n, K) tensor
    labels_ : list of (T_i,) int arrays, atom label per training sample
    transitions_ : (K, K) int array, T
    ends_ : (K,) int array
    gps_ : dict ``(i, j) -> GPPosterior`` (``(k, k)`` are the unitary patterns)
    transition_model_ : BayesianTransitionModel or None
    temperature_ : float, ``beta`` (1 for the count model)
    temperature_scores_ : dict ``beta -> mean Brier`` on the inner split (Bayesian, tempered)
    std_scale_ : float, factor on the positional std (1 unless fitted with ``beta``)
    std_scale_scores_ : dict ``s -> mean NLL`` on the inner split
    fit_time_s_ : float
    """

    def __init__(
        self,
        feature_set: str = "asnsc",
        n_atoms: int = 24,
        lam: float = 0.1,
        cell_size: float = 2.0,
        activeness: float = 1.0,
        min_segment: int = 15,
        max_points_per_gp: int = 200,
        gp_iters: int = 40,
        dt: float = DEFAULT_DT,
        obs_s: float = DEFAULT_OBS_S,
        horizon_s: float = DEFAULT_FUTURE_S,
        min_speed: float = 0.2,
        count_prior: bool = True,
        dict_max_iter: int = 150,
        init_pieces: int = 3,
        transition_model: str = "counts",
        transition_features: tuple[str, ...] = ("signals",),
        transition_config: Any = None,
        temper: bool = True,
        marginalize_source: bool = False,
        seed: int = 0,
        progress: bool = False,
    ):
        self.feature_set = feature_set
        self.n_atoms = n_atoms
        self.lam = lam
        self.cell_size = cell_size
        self.activeness = activeness
        self.min_segment = min_segment
        self.max_points_per_gp = max_points_per_gp
        self.gp_iters = gp_iters
        self.dt = dt
        self.obs_s = obs_s
        self.horizon_s = horizon_s
        self.min_speed = min_speed
        self.count_prior = count_prior
        self.dict_max_iter = dict_max_iter
        self.init_pieces = init_pieces
        self.transition_model = transition_model
        self.transition_features = transition_features
        self.transition_config = transition_config
        self.temper = temper
        self.marginalize_source = marginalize_source
        self.seed = seed
        self.progress = progress

    # ------------------------------------------------------------------ params
    _PARAMS = ("feature_set", "n_atoms", "lam", "cell_size", "activeness", "min_segment",
               "max_points_per_gp", "gp_iters", "dt", "obs_s", "horizon_s", "min_speed",
               "count_prior", "dict_max_iter", "init_pieces", "transition_model",
               "transition_features", "transition_config", "temper", "marginalize_source",
               "seed", "progress")

    def get_params(self) -> dict:
        return {k: getattr(self, k) for k in self._PARAMS}

    def __repr__(self) -> str:
        return f"CASNSC(feature_set={self.feature_set!r}, n_atoms={self.n_atoms})"

    @property
    def method(self) -> str:
        """Row name in result tables (``ASNSC``, ``CASNSC-1``, ..., ``B-CASNSC-3``)."""
        name = _METHOD_NAMES.get(self.feature_set, str(self.feature_set))
        return "B-" + name if self.transition_model == "bayes" else name

    def _validate_params(self) -> None:
        get_feature_set(self.feature_set)
        _check_number("n_atoms", self.n_atoms, 0, integer=True)
        _check_number("lam", self.lam, 0, strict=False)
        for name in ("cell_size", "activeness", "dt", "obs_s", "horizon_s"):
            _check_number(name, getattr(self, name))
        _check_number("min_segment", self.min_segment, 0, integer=True)
        _check_number("max_points_per_gp", self.max_points_per_gp, 1, integer=True)
        _check_number("gp_iters", self.gp_iters, 0, integer=True, strict=False)
        _check_number("dict_max_iter", self.dict_max_iter, 0, integer=True)
        _check_number("init_pieces", self.init_pieces, 0, integer=True)
        _check_number("min_speed", self.min_speed, 0, strict=False)
        for name in ("temper", "marginalize_source"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise TypeError(f"{name} must be a bool, got {getattr(self, name)!r}")
        if self.transition_model not in ("counts", "bayes"):
            raise ValueError(f"transition_model must be 'counts' or 'bayes', got "
                             f"{self.transition_model!r}")
        if self.transition_model == "bayes":
            from ..transitions.bayes import TransitionModelConfig, context_feature_names

            context_feature_names(self.transition_features)  # raises on unknown groups
            if not (self.transition_config is None
                    or isinstance(self.transition_config, TransitionModelConfig)):
                raise TypeError("transition_config must be a TransitionModelConfig or None, got "
                                f"{type(self.transition_config).__name__}")

    def _check_fitted(self) -> None:
        if not hasattr(self, "gps_"):
            raise NotFittedError(f"{self!r} is not fitted yet; call fit(tracks, scene) first")

    # ------------------------------------------------------------------ fit
    def _prepare(self, tracks: Any) -> TrackSet:
        tracks = as_trackset(tracks)
        if len(tracks) == 0:
            raise ValueError("cannot fit on an empty set of tracks")
        out = []
        for tr in tracks:
            if not tr.is_uniform(self.dt):
                tr = tr.resample(self.dt)
            if len(tr) < 2 * self.min_segment:
                raise ValueError(
                    f"track {tr.track_id!r} has {len(tr)} samples at dt={self.dt}; "
                    f"training tracks need at least {2 * self.min_segment}"
                )
            out.append(tr)
        return TrackSet(out)

    def fit(self, tracks: Any, scene: Scene | None = None) -> CASNSC:
        """Learn the dictionary, the transition counts and the GP motion patterns.

        Parameters
        ----------
        tracks : TrackSet or list of Track (resampled to ``dt`` if needed)
        scene : Scene, needed by context feature sets; its map's ``roi`` bounds the grid
            (without a scene the grid covers the tracks' bounding box plus one cell)

        Returns
        -------
        self
        """
        import time

        t0 = time.perf_counter()
        self._validate_params()
        fs = get_feature_set(self.feature_set)
        if scene is not None and not isinstance(scene, Scene):
            raise TypeError(f"scene must be a Scene or None, got {type(scene).__name__}")
        if fs.needs_scene and scene is None:
            raise ValueError(f"feature set {fs.name!r} needs a scene; pass fit(tracks, scene)")
        if self.transition_model == "bayes" and scene is None:
            raise ValueError("transition_model='bayes' needs a scene (its context features "
                             "read the signals and the corners)")
        tracks, grid, dic, seg = self.learn_dictionary(tracks, scene)
        self.grid_ = grid
        self.atoms_ = dic.atoms_
        self.codes_ = dic.codes_
        self.dictionary_ = dic
        self.labels_ = seg.labels
        self.transitions_ = seg.transitions
        self.ends_ = seg.ends
        self.gps_ = self._fit_gps(tracks, scene, seg)
        self.__dict__.pop("_bank_cache", None)
        self.transition_model_ = None
        self.temperature_ = 1.0
        self.temperature_scores_ = {}
        self.std_scale_ = 1.0
        self.std_scale_scores_ = {}
        if self.transition_model == "bayes":
            self.transition_model_ = self._fit_transition_model(tracks, seg, scene)
            if self.temper:
                (self.temperature_, self.temperature_scores_, self.std_scale_,
                 self.std_scale_scores_) = self._fit_temperature(tracks, scene)
        self.n_train_tracks_ = len(tracks)
        self.fit_time_s_ = time.perf_counter() - t0
        return self

    def learn_dictionary(self, tracks: Any, scene: Scene | None = None):
        """The first half of :meth:`fit`: grid, dictionary and segmentation, no GPs.

        Useful to choose ``n_atoms`` and ``lam`` cheaply (``experiments/dictionary_scan.py``).
        Sets no attributes.

        Returns
        -------
        tracks : TrackSet, resampled to ``dt``
        grid : GridSpec, over ``scene.map.roi`` (or the tracks' bounds plus one cell)
        dictionary : fitted SparseDictionary
        segmentation : Segmentation of ``tracks``
        """
        self._validate_params()
        tracks = self._prepare(tracks)
        if self.n_atoms > len(tracks):
            raise ValueError(
                f"n_atoms={self.n_atoms} exceeds the number of training tracks ({len(tracks)})"
            )
        if scene is not None:
            bounds = scene.map.roi
        else:
            xmin, ymin, xmax, ymax = tracks.bounds()
            c = self.cell_size
            bounds = (xmin - c, ymin - c, xmax + c, ymax + c)
        grid = GridSpec.from_bounds(bounds, self.cell_size)
        Z = encode_tracks(tracks, grid, self.dt, self.activeness, self.min_speed)
        pieces = encode_tracks(self._pieces(tracks), grid, self.dt, self.activeness,
                               self.min_speed)
        pieces = pieces[pieces.abs().sum(1) > 0]
        dic = SparseDictionary(DictionaryConfig(
            n_atoms=int(self.n_atoms), lam=float(self.lam), max_iter=int(self.dict_max_iter),
            seed=int(self.seed))).fit(Z, init_candidates=pieces)
        seg = segment_tracks(tracks, dic.atoms_, dic.codes_, grid, self.dt,
                             min_length=int(self.min_segment), min_speed=self.min_speed)
        return tracks, grid, dic, seg

    _MAX_SEED_PIECES = 2048

    def _pieces(self, tracks: TrackSet) -> list[Track]:
        """Each track cut into ``init_pieces`` equal consecutive pieces (dictionary seeds).

        k-means++ needs candidates, not all of them: beyond ``_MAX_SEED_PIECES`` (2048, i.e.
        682 tracks at 3 pieces) a seeded subset of the pieces is kept, which bounds the
        memory of the seeding step on thousands of tracks.
        """
        out = []
        n = int(self.init_pieces)
        for tr in tracks:
            edges = np.linspace(0, len(tr), n + 1).astype(int)
            for a, b in zip(edges[:-1], edges[1:]):
                if b - a >= 2:
                    out.append(tr.replace(t=tr.t[a:b], xy=tr.xy[a:b], labels=None))
        if len(out) > self._MAX_SEED_PIECES:
            keep = np.random.default_rng(int(self.seed)).choice(
                len(out), self._MAX_SEED_PIECES, replace=False)
            out = [out[i] for i in np.sort(keep)]
        return out

    def _pattern_data(self, tracks: TrackSet, scene: Scene | None, seg: Segmentation):
        """Training samples ``(X, U)`` per pattern key ``(i, j)``."""
        fs = get_feature_set(self.feature_set)
        data: dict[tuple[int, int], list[tuple[np.ndarray, np.ndarray]]] = {}
        for tr, lab in zip(tracks, seg.labels):
            u, _, moving = unit_velocity(tr.xy, self.dt, self.min_speed)
            u = _to_frame(fs.rotations(tr.xy, scene), u)
            X = fs(tr.xy, tr.t, scene)  # (T, d)
            rs = runs(lab)
            for r, (atom, a, b) in enumerate(rs):
                m = moving[a:b]
                data.setdefault((atom, atom), []).append((X[a:b][m], u[a:b][m]))
                if r + 1 < len(rs):
                    nxt, _, c = rs[r + 1]
                    m2 = moving[a:c]
                    data.setdefault((atom, nxt), []).append((X[a:c][m2], u[a:c][m2]))
        return {k: (np.concatenate([x for x, _ in v]), np.concatenate([y for _, y in v]))
                for k, v in data.items()}

    def _fit_gps(self, tracks: TrackSet, scene: Scene | None, seg: Segmentation):
        data = self._pattern_data(tracks, scene, seg)
        cfg = GPConfig(max_points=int(self.max_points_per_gp), n_iter=int(self.gp_iters))
        keys = sorted(k for k, (X, _) in data.items() if X.shape[0] >= 2)
        posts = fit_motion_gps([data[k] for k in keys], cfg, progress=self.progress,
                               desc=f"GP patterns ({self.feature_set})")
        return dict(zip(keys, posts))

    def _fit_transition_model(self, tracks: TrackSet, seg: Segmentation, scene: Scene):
        """The Pyro transition model on this segmentation, over the predictor's candidates."""
        from ..transitions.bayes import (
            BayesianTransitionModel,
            TransitionModelConfig,
            transition_dataset,
        )

        cfg = self.transition_config or TransitionModelConfig(seed=int(self.seed))
        data = transition_dataset(tracks, seg.labels, scene, features=self.transition_features)
        K = int(self.atoms_.shape[0])
        support = {k: self.candidates(k) for k in range(K) if (k, k) in self.gps_}
        return BayesianTransitionModel(cfg).fit(data, support, unsupported="drop")

    _TEMPERATURES = (0.0, 0.001, 0.003, 0.01, 0.03, 0.1, 0.3, 1.0)
    _STD_SCALES = (1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0)

    def _fit_temperature(self, tracks: TrackSet, scene: Scene) -> tuple[float, dict, float, dict]:
        """Choose ``beta`` in ``w_j ∝ p(j | k_hat, c) P(t' | GP_{k_hat j})^beta`` on training
        data only.

        The training tracks are split by track (seeded, 80/20); a copy of this estimator
        (``temper=False``) is fitted on the 80 % and predicts the ``decision`` cases of the
        20 % (``sliding`` cases when the scene has no corner zones). Each ``beta`` of
        ``_TEMPERATURES`` re-weights the same candidates; the one with the lowest mean Brier
        score of the weights against the correct candidate
        (:func:`~bayes_casnsc.metrics.correct_candidate`) is kept (ties: the larger ``beta``).
        The GP likelihood of a 2.5 s observation sums ~25 per-sample terms, so it is far
        sharper than its evidence about the *next* atom warrants; ``beta`` measures how much
        of it to trust.

        With ``beta`` fixed, a factor ``s`` of ``_STD_SCALES`` on the positional std is chosen
        the same way, by the mean mixture NLL of the true futures
        (:func:`~bayes_casnsc.metrics.mixture_nll`): the rolled-out GP variance describes
        heading noise along one pattern, not the spread of real futures.

        Returns
        -------
        beta, {beta: mean Brier}, s, {s: mean NLL}
        """
        from ..evaluation import metrics as M
        from ..evaluation.cross_validation import decision_cases, sliding_cases

        ids = list(tracks.ids)
        rng = np.random.default_rng(int(self.seed) + 7)
        perm = rng.permutation(len(ids))
        n_val = max(1, len(ids) // 5)
        val = tracks.subset([ids[i] for i in perm[:n_val]])
        inner = tracks.subset([ids[i] for i in perm[n_val:]])
        try:
            cases = decision_cases(val, scene)
        except ValueError:
            cases = []
        if len(cases) < 5:
            cases += sliding_cases(val)
        if not cases or len(inner) < max(2, int(self.n_atoms)):
            return 1.0, {}, 1.0, {}
        params = {**self.get_params(), "temper": False, "progress": False}
        sub = CASNSC(**params).fit(inner, scene)
        b = sub.predict_batch([c.window.observed for c in cases], scene,
                              [c.window.t_now for c in cases])
        correct = []
        for i, c in enumerate(cases):
            m = b.mask[i].numpy()
            correct.append(int(M.correct_candidate(b.paths[i].numpy()[m], np.ones(m.sum()),
                                                   c.window.observed.xy[-1], c.window.future.xy)))
        scores = {}
        for beta in self._TEMPERATURES:
            w = torch.softmax(beta * b.log_likelihoods.nan_to_num(neginf=0.0) + b.log_prior,
                              dim=1).numpy()
            briers = [float(M.brier_score(w[i][b.mask[i].numpy()], correct[i]))
                      for i in range(len(cases))]
            scores[beta] = float(np.mean(briers))
        best = min(scores.values())
        beta = max(bt for bt, v in scores.items() if v <= best + 1e-12)
        w = torch.softmax(beta * b.log_likelihoods.nan_to_num(neginf=0.0) + b.log_prior,
                          dim=1).numpy()
        nll = {}
        for sc in self._STD_SCALES:
            vals = []
            for i, c in enumerate(cases):
                m = b.mask[i].numpy()
                vals.append(float(M.mixture_nll(b.paths[i].numpy()[m], sc * b.std[i].numpy()[m],
                                                w[i][m], c.window.future.xy)))
            nll[sc] = float(np.mean(vals))
        scale = min(nll, key=nll.get)
        return float(beta), scores, float(scale), nll

    # ------------------------------------------------------------------ predict
    def _observed(self, observed: Any) -> Track:
        if not isinstance(observed, Track):
            raise TypeError(f"observed must be a Track, got {type(observed).__name__}")
        tr = observed if observed.is_uniform(self.dt) else observed.resample(self.dt)
        n_obs = int(round(self.obs_s / self.dt)) + 1
        if len(tr) < n_obs:
            raise ValueError(
                f"observed track {observed.track_id!r} has {len(tr)} samples at dt={self.dt}; "
                f"the observation window of {self.obs_s} s needs {n_obs}"
            )
        return tr.slice_time(tr.t[-n_obs], tr.t[-1]) if len(tr) > n_obs else tr

    def source_log_likelihoods(self, observed: Track, scene: Scene | None = None) -> np.ndarray:
        """``log P(t' | GP^uni_k)`` for every atom ``k``: ``(K,)`` (``-inf`` without a pattern)."""
        self._check_fitted()
        return self._source_ll(*self._observed_features(self._observed(observed), scene))

    def _source_ll(self, X: torch.Tensor, U: torch.Tensor) -> np.ndarray:
        ll = np.full(int(self.atoms_.shape[0]), -np.inf)
        for k in range(ll.size):
            gp = self.gps_.get((k, k))
            if gp is not None:
                ll[k] = float(gp.log_likelihood(X, U))
        return ll

    def _observed_features(self, tr: Track, scene: Scene | None):
        fs = get_feature_set(self.feature_set)
        if fs.needs_scene and scene is None:
            raise ValueError(f"feature set {fs.name!r} needs a scene to predict; got None")
        u, _, moving = unit_velocity(tr.xy, self.dt, self.min_speed)
        if moving.sum() < 2:  # (nearly) standing still: no heading information, use all samples
            moving = np.ones(len(tr), dtype=bool)
        X = fs(tr.xy[moving], tr.t[moving], scene)
        u = _to_frame(fs.rotations(tr.xy[moving], scene), u[moving])
        return torch.from_numpy(X), torch.from_numpy(u)

    def candidates(self, k_hat: int) -> list[int]:
        """Next atoms considered from source atom ``k_hat`` (see the module docstring)."""
        self._check_fitted()
        T = self.transitions_
        out = [j for j in np.flatnonzero(T[k_hat] > 0) if j != k_hat and (k_hat, j) in self.gps_]
        if self.ends_[k_hat] > 0 or not out:
            out.append(k_hat)
        return [int(j) for j in out]

    def rollout(self, gp: GPPosterior, p0: np.ndarray, speed: float, t_now: float,
                scene: Scene | None, init_dir: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Roll one GP pattern out for ``horizon_s``: path ``(H, 2)`` and std ``(H,)``."""
        fs = get_feature_set(self.feature_set)
        H = int(round(self.horizon_s / self.dt))
        step = speed * self.dt
        p = np.asarray(p0, dtype=np.float64).copy()
        direction = np.asarray(init_dir, dtype=np.float64)
        var = 0.0
        path = np.empty((H, 2))
        std = np.empty(H)
        for h in range(H):
            X = torch.from_numpy(fs(p[None], np.array([t_now]), scene))
            mean, v = gp.predict(X)
            mu = mean[0].numpy()
            R = fs.rotations(p[None], scene)
            if R is not None:
                mu = R[0].T @ mu  # back from the feature set's velocity frame to the world
            nrm = float(np.linalg.norm(mu))
            if nrm > 1e-6:
                direction = mu / nrm
            p = p + step * direction
            var += step * step * float((v[0] + gp.noise).mean())
            path[h] = p
            std[h] = np.sqrt(var)
        return path, std

    def predict(self, observed: Track, scene: Scene | None = None,
                t_now: float | None = None) -> PredictionSet:
        """Predict the set of futures of an observed track (Algorithm 1).

        The batch of one of :meth:`predict_batch` (the batched tensor path).

        Parameters
        ----------
        observed : Track, at least ``obs_s`` long (the last ``obs_s`` seconds are used)
        scene : Scene, required by context feature sets
        t_now : float, prediction time (default: the last observed time); signals are read
            at this time during the rollout

        Returns
        -------
        PredictionSet with ``paths (J, H, 2)``, ``std (J, H)``, ``weights (J,)``, ``atoms (J,)``.
        """
        b = self.predict_batch([observed], scene, None if t_now is None else [t_now])
        return self._as_prediction_set(b, 0)

    def _as_prediction_set(self, b, i: int) -> PredictionSet:
        m = b.mask[i].cpu().numpy()
        ll_src = b.source_log_likelihoods[i].cpu().double().numpy()
        post = np.exp(ll_src - ll_src.max())
        post /= post.sum()
        w = b.weights[i].cpu().double().numpy()[m]
        return PredictionSet(
            paths=b.paths[i].cpu().double().numpy()[m], std=b.std[i].cpu().double().numpy()[m],
            weights=w / w.sum(), atoms=b.atoms[i].cpu().numpy()[m],
            t=b.t.cpu().double().numpy(), t_now=float(b.t_now[i]),
            p0=b.p0[i].cpu().double().numpy(), method=self.method,
            source_atom=int(b.source_atom[i]), source_posterior=post,
            log_likelihoods=b.log_likelihoods[i].cpu().double().numpy()[m],
        )

    def predict_sets(self, observed_tracks: Sequence[Track], scene: Scene | None = None,
                     t_now: Sequence[float] | float | None = None, **kw) -> list[PredictionSet]:
        """:meth:`predict_batch` unpacked into one :class:`PredictionSet` per track."""
        b = self.predict_batch(observed_tracks, scene, t_now, **kw)
        return [self._as_prediction_set(b, i) for i in range(len(b))]

    # ------------------------------------------------------------------ batched path
    def gp_bank(self, dtype: torch.dtype = torch.float64,
                device: str | torch.device = "cpu") -> GPBank:
        """The fitted GP patterns as one padded :class:`~bayes_casnsc.rollout.GPBank`
        (built once per dtype and device, then cached)."""
        self._check_fitted()
        cache = self.__dict__.setdefault("_bank_cache", {})
        key = (dtype, str(torch.device(device)))
        if key not in cache:
            keys = sorted(self.gps_)
            cache[key] = (GPBank([self.gps_[k] for k in keys], dtype=dtype, device=device),
                          {k: g for g, k in enumerate(keys)})
        return cache[key][0]

    def _unitary_entries(self, bank: GPBank, dtype, uni_k: list[int]):
        """The unitary patterns' parameters gathered once (cached beside the bank)."""
        cache = self.__dict__["_bank_cache"]
        key = ("unitary", dtype, str(bank.device))
        if key not in cache:
            gidx = self._gp_index()
            cache[key] = (bank.subset([gidx[(k, k)] for k in uni_k]), None)
        return cache[key][0]

    def _gp_index(self) -> dict:
        self.gp_bank()
        return next(v[1] for v in self.__dict__["_bank_cache"].values() if v[1] is not None)

    @torch.inference_mode()
    def predict_batch(self, observed_tracks: Sequence[Track], scene: Scene | None = None,
                      t_now: Sequence[float] | float | None = None, *,
                      device: str | torch.device = "cpu", dtype: torch.dtype = torch.float64,
                      memory_mb: float = 64.0) -> BatchPrediction:
        """Predict many pedestrians at once: one tensor program for all candidates.

        Source likelihoods under every unitary pattern, candidate likelihoods and the
        rollouts of every candidate of every pedestrian run as batched tensor algebra on
        the cached GP posteriors (:mod:`bayes_casnsc.rollout`); the result equals
        :meth:`predict` track by track.

        Parameters
        ----------
        observed_tracks : sequence of ``P`` Tracks, each at least ``obs_s`` long
        scene : Scene, required by context feature sets (one scene for the batch)
        t_now : prediction times ``(P,)`` or one float (default: each track's last time)
        device : torch device of the computation (``"cuda"`` when available)
        dtype : float64 (default) or float32
        memory_mb : budget for the largest intermediate of the likelihood stages

        Returns
        -------
        BatchPrediction with ``paths (P, J, H, 2)``, ``std (P, J, H)``, ``weights (P, J)``
        and ``mask (P, J)``, ``J`` the largest number of candidates in the batch. Runs under
        ``torch.inference_mode()`` (about 20% less per-operation overhead); the returned
        tensors are inference tensors (clone them to use them in autograd).
        """
        import time

        t_start = time.perf_counter()
        timing: dict[str, float] = {}
        self._check_fitted()
        fs = get_feature_set(self.feature_set)
        if fs.needs_scene and scene is None:
            raise ValueError(f"feature set {fs.name!r} needs a scene to predict; got None")
        if isinstance(observed_tracks, Track):
            raise TypeError("predict_batch takes a sequence of Tracks; use predict for one")
        obs = [self._observed(o) for o in observed_tracks]
        P = len(obs)
        if P == 0:
            raise ValueError("predict_batch needs at least one observed track")
        last = np.array([tr.t[-1] for tr in obs], dtype=np.float64)
        if t_now is None:
            tn = last
        else:
            tn = np.broadcast_to(np.asarray(t_now, dtype=np.float64), (P,)).copy() \
                if np.ndim(t_now) == 0 or len(t_now) == P else None
            if tn is None:
                raise ValueError(f"t_now must be one time or {P} times, got {len(t_now)}")
            if not np.all(np.isfinite(tn)):
                raise ValueError(f"t_now must be finite, got {tn}")
        bank = self.gp_bank(dtype, device)
        gidx = self._gp_index()
        kw = dict(dtype=dtype, device=bank.device)
        H = int(round(self.horizon_s / self.dt))
        K = int(self.atoms_.shape[0])

        # observed features of all pedestrians at once: (P, n, d), (P, n, 2), (P, n)
        xy = np.stack([tr.xy for tr in obs])  # (P, n, 2)
        ts = np.stack([tr.t for tr in obs])  # (P, n)
        n = xy.shape[1]
        u, speed, moving = unit_velocity(xy, self.dt, self.min_speed)
        still = moving.sum(1) < 2  # (nearly) standing still: use all samples
        mask = moving.copy()
        mask[still] = True
        Xo = fs(xy.reshape(-1, 2), ts.reshape(-1), scene)  # (P*n, d)
        Uo = _to_frame(fs.rotations(xy.reshape(-1, 2), scene), u.reshape(-1, 2))
        Xo = torch.as_tensor(Xo, **kw).reshape(P, n, -1)
        Uo = torch.as_tensor(Uo, **kw).reshape(P, n, 2)
        mask_t = torch.as_tensor(mask, device=bank.device)
        has_moving = moving.any(1)
        mean_speed = np.where(
            has_moving, (speed * moving).sum(1) / np.maximum(moving.sum(1), 1), speed.mean(1))
        k6 = min(n, 6)
        disp = xy[:, -1] - xy[:, -k6]
        init_dir = disp / np.maximum(np.linalg.norm(disp, axis=1, keepdims=True), 1e-9)

        timing["observed_s"] = time.perf_counter() - t_start
        # 1. source likelihoods under all unitary patterns: (P, K)
        uni_k = [k for k in range(K) if (k, k) in self.gps_]
        if not uni_k:
            raise RuntimeError("the fitted model has no unitary GP pattern")
        uni = self._unitary_entries(bank, dtype, uni_k)
        step_p = max(1, uni.rows_per_chunk(n, memory_mb) // len(uni_k))
        ll_src = torch.full((P, K), -math.inf, **kw)
        cols = torch.as_tensor(uni_k, device=bank.device)
        for a in range(0, P, step_p):
            b = min(P, a + step_p)
            m = (b - a) * n
            ll = uni.log_likelihood(Xo[a:b].reshape(1, m, -1).expand(len(uni_k), m, -1),
                                    Uo[a:b].reshape(1, m, 2).expand(len(uni_k), m, 2),
                                    mask_t[a:b].reshape(1, m).expand(len(uni_k), m))
            ll_src[a:b, cols] = ll.reshape(len(uni_k), b - a, n).sum(-1).T
        k_hat = ll_src.argmax(1).cpu().numpy()
        timing["source_s"] = time.perf_counter() - t_start - sum(timing.values())

        # 2. candidate rows (pedestrian, source atom, next atom), the GP and log prior of each
        sources = self._source_sets(k_hat, ll_src)
        cand = {k: self.candidates(int(k)) for k in {k for src in sources for k, _ in src}}
        rp, rk, rj, rc, rs = [], [], [], [], []
        for i, src in enumerate(sources):
            for k, lpk in src:
                rp += [i] * len(cand[k])
                rk += [k] * len(cand[k])
                rj += cand[k]
                rc += list(range(len(cand[k])))
                rs += [lpk] * len(cand[k])
        row_ped, row_k, row_j = np.array(rp), np.array(rk), np.array(rj, dtype=np.int64)
        row_slot = np.concatenate([np.arange(n) for n in np.bincount(row_ped, minlength=P)])
        row_gp = np.array([gidx[(int(k), int(j))] for k, j in zip(row_k, row_j)])
        row_lp = self._row_log_prior(row_ped, row_k, row_j, np.array(rc), np.array(rs),
                                     xy[:, -1], tn, scene)
        entry_gp, slot = entry_layout(row_gp)
        E, c = slot.shape
        valid = slot >= 0
        srow = np.where(valid, slot, 0)
        sped = row_ped[srow]  # (E, c) pedestrian of each slot
        ent = bank.subset(entry_gp)

        # 3. candidate likelihoods in the entry layout: (E, c)
        step_e = ent.rows_per_chunk(c * n, memory_mb)
        ll_rows = torch.empty(E, c, **kw)
        ped_t = torch.as_tensor(sped, device=bank.device)
        valid_t = torch.as_tensor(valid, device=bank.device)
        for a in range(0, E, step_e):
            b = min(E, a + step_e)
            sub = ent[a:b]
            pe = ped_t[a:b]
            msk = mask_t[pe] & valid_t[a:b, :, None]  # (e, c, n)
            ll = sub.log_likelihood(Xo[pe].reshape(b - a, c * n, -1),
                                    Uo[pe].reshape(b - a, c * n, 2), msk.reshape(b - a, c * n))
            ll_rows[a:b] = ll.reshape(b - a, c, n).sum(-1)

        timing["candidates_s"] = time.perf_counter() - t_start - sum(timing.values())
        # 4. rollouts of every row, all together
        program = self._batch_program(fs, scene, tn, dtype, bank.device)
        paths_e, std_e = rollout_entries(
            ent, program, torch.as_tensor(xy[:, -1][sped], **kw), ped_t,
            torch.as_tensor(mean_speed[sped], **kw), torch.as_tensor(init_dir[sped], **kw),
            H, self.dt, memory_mb)

        timing["rollout_s"] = time.perf_counter() - t_start - sum(timing.values())
        # 5. back to (P, J): weights = softmax(ll + log prior) over each pedestrian's rows
        J = int(row_slot.max()) + 1
        e_idx, c_idx = np.nonzero(valid)
        rows = slot[e_idx, c_idx]
        pi = torch.as_tensor(row_ped[rows], device=bank.device)
        pj = torch.as_tensor(row_slot[rows], device=bank.device)
        ei = torch.as_tensor(e_idx, device=bank.device)
        ci = torch.as_tensor(c_idx, device=bank.device)
        paths = torch.zeros(P, J, H, 2, **kw)
        std = torch.zeros(P, J, H, **kw)
        lls = torch.full((P, J), -math.inf, **kw)
        paths[pi, pj] = paths_e[ei, ci]
        std[pi, pj] = std_e[ei, ci]
        lls[pi, pj] = ll_rows[ei, ci]
        atoms = torch.full((P, J), -1, dtype=torch.long, device=bank.device)
        atoms[pi, pj] = torch.as_tensor(row_j[rows], device=bank.device)
        cmask = atoms >= 0
        lp = torch.zeros(P, J, **kw)
        lp[pi, pj] = torch.as_tensor(row_lp[rows], **kw)
        lp = torch.where(cmask, lp, torch.full_like(lp, -math.inf))
        logw = float(self.temperature_) * lls.nan_to_num(neginf=0.0) + lp
        weights = torch.softmax(logw, dim=1)
        return BatchPrediction(
            paths=paths, std=float(getattr(self, "std_scale_", 1.0)) * std, weights=weights, mask=cmask, atoms=atoms,
            log_likelihoods=lls, log_prior=lp, source_atom=torch.as_tensor(k_hat), source_log_likelihoods=ll_src,
            p0=torch.as_tensor(xy[:, -1], **kw), t_now=torch.as_tensor(tn, **kw),
            t=torch.as_tensor(self.dt * np.arange(1, H + 1), **kw),
            timing={**timing, "total_s": time.perf_counter() - t_start},
        )

    def _source_sets(self, k_hat: np.ndarray, ll_src: torch.Tensor) -> list[list]:
        """Per pedestrian, the source atoms whose candidates are rolled out, with their log
        posterior weight: ``[(k_hat, 0.0)]`` (the paper's argmax), or with
        ``marginalize_source`` (Bayesian model) every atom of tempered posterior
        ``softmax(beta log P(t' | GP^uni_k))`` at least ``1e-3``, at most the top 3, renormalised.
        """
        if self.transition_model_ is None or not self.marginalize_source:
            return [[(int(k), 0.0)] for k in k_hat]
        logp = torch.log_softmax(float(self.temperature_) * ll_src.double(), dim=1).cpu().numpy()
        out = []
        for i in range(logp.shape[0]):
            top = [int(k) for k in np.argsort(-logp[i])[:3] if logp[i, k] >= np.log(1e-3)]
            top = top or [int(k_hat[i])]
            lz = np.logaddexp.reduce(logp[i, top])
            out.append([(k, float(logp[i, k] - lz)) for k in top])
        return out

    def _row_log_prior(self, row_ped, row_k, row_j, row_c, row_lsrc, p_last, t_now, scene):
        """Log prior of each candidate row: the count prior ``log max(T[k, j], 0.5)`` (or
        ``ends[k]`` for staying; 0 without ``count_prior``), or with the Bayesian model
        ``log p(k | t') + log p(j | k, c)``, the context read at the last observed position
        and ``t_now``."""
        if self.transition_model_ is None:
            if not self.count_prior:
                return np.zeros(row_k.shape[0])
            prior = np.where(row_j == row_k, self.ends_[row_k], self.transitions_[row_k, row_j])
            return np.log(np.maximum(prior.astype(np.float64), 0.5))
        from ..transitions.bayes import transition_context

        phi, _ = transition_context(p_last, t_now, scene, self.transition_features)
        out = row_lsrc.astype(np.float64).copy()
        for k in np.unique(row_k):
            sel = np.flatnonzero(row_k == k)
            pr = self.transition_model_.predict_proba(int(k), phi[row_ped[sel]])  # (m, J_k)
            out[sel] += np.log(np.maximum(pr[np.arange(sel.size), row_c[sel]], 1e-300))
        return out

    @staticmethod
    def _batch_program(fs, scene, t_now: np.ndarray, dtype, device):
        """The feature set's torch program, or its numpy functions on all rows at once."""
        if fs.batch is not None:
            return fs.batch(scene, t_now, dtype, device)

        def program(xy, ped):
            p = xy.detach().cpu().double().numpy()
            X = fs(p, t_now[ped.cpu().numpy()], scene)
            R = fs.rotations(p, scene)
            return (torch.as_tensor(X, dtype=dtype, device=device),
                    None if R is None else torch.as_tensor(R, dtype=dtype, device=device))

        return program

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | os.PathLike) -> Path:
        """Write the fitted model to ``path`` (a torch file of tensors and plain values)."""
        self._check_fitted()
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        params = self.get_params()
        if params["transition_config"] is not None:
            from dataclasses import asdict

            params["transition_config"] = asdict(params["transition_config"])
        params["transition_features"] = list(params["transition_features"])
        state = {
            "format": MODEL_FORMAT,
            "params": params,
            "grid": self.grid_.to_dict(),
            "atoms": self.atoms_,
            "codes": self.codes_,
            "labels": [torch.from_numpy(np.asarray(x)) for x in self.labels_],
            "transitions": torch.from_numpy(self.transitions_),
            "ends": torch.from_numpy(self.ends_),
            "gps": {f"{i},{j}": gp.to_state() for (i, j), gp in self.gps_.items()},
            "n_train_tracks": self.n_train_tracks_,
            "fit_time_s": self.fit_time_s_,
            "temperature": float(self.temperature_),
            "std_scale": float(self.std_scale_),
            "std_scale_scores": {str(k): float(v) for k, v in self.std_scale_scores_.items()},
            "temperature_scores": {str(k): float(v) for k, v in self.temperature_scores_.items()},
            "transition_model": (None if self.transition_model_ is None
                                 else _tm_state(self.transition_model_)),
        }
        torch.save(state, path)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> CASNSC:
        """Load a model written by :meth:`save` (custom feature sets must be registered first)."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"model file not found: {path}")
        try:
            state = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as exc:  # torch raises several types for a non-model file
            raise ValueError(f"{path} is not a bayes_casnsc model file ({type(exc).__name__})") from None
        if not isinstance(state, dict) or state.get("format") != MODEL_FORMAT:
            raise ValueError(f"{path} is not a bayes_casnsc model file (format {MODEL_FORMAT!r} expected)")
        params = dict(state["params"])
        if params.get("transition_config") is not None:
            from ..transitions.bayes import TransitionModelConfig

            params["transition_config"] = TransitionModelConfig(**params["transition_config"])
        if "transition_features" in params:
            params["transition_features"] = tuple(params["transition_features"])
        model = cls(**params)
        model._validate_params()
        model.grid_ = GridSpec(**state["grid"])
        model.atoms_ = state["atoms"]
        model.codes_ = state["codes"]
        model.labels_ = [x.numpy() for x in state["labels"]]
        model.transitions_ = state["transitions"].numpy()
        model.ends_ = state["ends"].numpy()
        model.gps_ = {}
        for key, st in state["gps"].items():
            i, j = (int(v) for v in key.split(","))
            model.gps_[(i, j)] = GPPosterior.from_state(st)
        model.n_train_tracks_ = state["n_train_tracks"]
        model.fit_time_s_ = state["fit_time_s"]
        model.temperature_ = float(state.get("temperature", 1.0))
        model.temperature_scores_ = {float(k): v for k, v in
                                     state.get("temperature_scores", {}).items()}
        model.std_scale_ = float(state.get("std_scale", 1.0))
        model.std_scale_scores_ = {float(k): v for k, v in
                                   state.get("std_scale_scores", {}).items()}
        tm = state.get("transition_model")
        model.transition_model_ = None if tm is None else _tm_from_state(tm, model)
        return model


def _tm_state(tm) -> dict:
    return tm.to_state()


def _tm_from_state(state: dict, model: CASNSC):
    from ..transitions.bayes import BayesianTransitionModel

    return BayesianTransitionModel.from_state(state)
