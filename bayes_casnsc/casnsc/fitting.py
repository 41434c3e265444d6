"""The stages of :meth:`CASNSC.fit` (Algorithm 1, lines 1-10).

1. :func:`prepare_tracks`: resample to ``dt``; leave out tracks too short to train on (with
   a :class:`~bayes_casnsc.exceptions.DataWarning` that counts them);
2. :func:`learn_dictionary`: the grid, the semi-nonnegative sparse dictionary (seeded from
   track pieces, :func:`seed_pieces`) and the segmentation with its transition counts;
3. :func:`fit_patterns`: one GP pair per unitary and transition pattern;
4. (B-CASNSC) :func:`fit_transition_model`: the Pyro transition model over the candidates;
5. (``speed_spread="training"``) :func:`fit_speed_spread`: the constant-velocity model's speed
   error on the training windows, added to the pattern candidates' positional std.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..data.tracks import Track, TrackSet, as_trackset
from ..dictionary.frames import grid_frame
from ..dictionary.grid import GridSpec, check_outlier_samples, encode_tracks, tracks_grid_bounds
from ..dictionary.segmentation import Segmentation, segment_tracks
from ..dictionary.sparse_coding import DictionaryConfig, SparseDictionary
from ..exceptions import DataError, DataWarning
from ..features import FeatureSet
from ..patterns.data import pattern_data
from ..patterns.gp import GPConfig, GPPosterior, fit_motion_gps
from ..scene.scene import Scene
from ..transitions import BayesianTransitionModel, TransitionModelConfig, transition_dataset

__all__ = ["DictionaryStage", "prepare_tracks", "auto_n_atoms", "TRACKS_PER_ATOM",
           "MAX_AUTO_ATOMS", "seed_pieces", "learn_dictionary",
           "fit_patterns", "fit_transition_model", "fit_speed_spread", "MAX_SEED_PIECES"]

#: k-means++ seeding needs candidates, not all of them: beyond this many pieces a seeded
#: subset is kept (2048 pieces are 682 tracks at 3 pieces), which bounds its memory.
MAX_SEED_PIECES = 2048


@dataclass(frozen=True, eq=False)
class DictionaryStage:
    """What :func:`learn_dictionary` learns.

    Attributes
    ----------
    tracks : TrackSet, the training tracks resampled to ``dt``
    grid : GridSpec
    dictionary : fitted SparseDictionary (``atoms_ (K, 3G)``, ``codes_ (n, K)``)
    segmentation : Segmentation (labels per sample, transitions ``T (K, K)``, ends ``(K,)``)
    """

    tracks: TrackSet
    grid: GridSpec
    dictionary: SparseDictionary
    segmentation: Segmentation


#: ``n_atoms="auto"``: one atom per this many training tracks ...
TRACKS_PER_ATOM = 4
#: ... and at most this many atoms (the paper's K).
MAX_AUTO_ATOMS = 24


def auto_n_atoms(n_tracks: int) -> int:
    r"""The dictionary size of ``n_atoms="auto"`` for ``n_tracks`` training tracks.

    .. math:: K = \min\bigl(K_{max},\ \max(\min(4, n),\ \lfloor n / 4 \rfloor)\bigr),
        \qquad K_{max} = 24,

    so that each atom is backed by about four tracks: with one or two tracks per atom every
    pattern is a memorised track and every transition is seen once. A rule of the training-set size only, never of test data.
    """
    n = int(n_tracks)
    return int(min(MAX_AUTO_ATOMS, max(min(4, n), n // TRACKS_PER_ATOM)))


def prepare_tracks(tracks: Any, dt: float, min_segment: int) -> TrackSet:
    """Training tracks resampled to ``dt``; a track needs ``2 min_segment`` samples.

    Shorter tracks are left out with one :class:`~bayes_casnsc.exceptions.DataWarning` that
    counts them; :class:`~bayes_casnsc.exceptions.DataError` when none is left.
    """
    tracks = as_trackset(tracks)
    if len(tracks) == 0:
        raise DataError("cannot fit on an empty set of tracks")
    out, short = [], []
    for tr in tracks:
        if not tr.is_uniform(dt):
            tr = tr.resample(dt)
        (short if len(tr) < 2 * min_segment else out).append(tr)
    if not out:
        raise DataError(
            f"all {len(tracks)} training tracks are shorter than {2 * min_segment} samples at "
            f"dt={dt} (the longest has {max(len(t) for t in short)}); lower min_segment or "
            "pass longer tracks")
    if short:
        warnings.warn(
            f"left out {len(short)} of {len(tracks)} training tracks shorter than "
            f"{2 * min_segment} samples at dt={dt} (e.g. {short[0].track_id!r}, "
            f"{len(short[0])} samples); fitting on {len(out)}", DataWarning, stacklevel=3)
    return TrackSet(out)


def seed_pieces(tracks: Sequence[Track], n_pieces: int, seed: int) -> list[Track]:
    """Each track cut into ``n_pieces`` equal consecutive pieces (dictionary seeds); at most
    :data:`MAX_SEED_PIECES` of them (a seeded subset, in order)."""
    out = []
    for tr in tracks:
        edges = np.linspace(0, len(tr), int(n_pieces) + 1).astype(int)
        for a, b in zip(edges[:-1], edges[1:]):
            if b - a >= 2:
                out.append(tr.replace(t=tr.t[a:b], xy=tr.xy[a:b], labels=None))
    if len(out) > MAX_SEED_PIECES:
        keep = np.random.default_rng(int(seed)).choice(len(out), MAX_SEED_PIECES, replace=False)
        out = [out[i] for i in np.sort(keep)]
    return out


def learn_dictionary(tracks: Any, scene: Scene | None, *, n_atoms: int | str, lam: float,
                     cell_size: float, activeness: float, min_segment: int, dt: float,
                     min_speed: float, dict_max_iter: int, init_pieces: int,
                     seed: int, frame: str = "world") -> DictionaryStage:
    """Grid, dictionary and segmentation (ASNSC); ``n_atoms="auto"`` is
    :func:`auto_n_atoms` of the tracks kept.

    With ``frame="world"`` the grid covers ``scene.map.roi`` (or the tracks' bounding box
    plus one cell without a scene); with ``frame="corner"`` every sample is encoded and
    segmented in its nearest corner's frame (:mod:`~bayes_casnsc.dictionary.frames`) and the
    grid covers the samples' corner-frame positions plus one cell.

    A sample far outside the data's robust extent is refused first, naming its track and row
    as given (:func:`~bayes_casnsc.dictionary.grid.check_outlier_samples`; in the corner
    frame, of the corner-frame positions, so that a pooled scene's far-apart intersections
    are not outliers of each other): it would stretch the grid, or enter the GP patterns as
    a far-away input."""
    tracks = as_trackset(tracks)
    fr = grid_frame(frame, scene)
    check_outlier_samples(tracks if fr is None else fr.tracks(tracks))
    tracks = prepare_tracks(tracks, dt, min_segment)
    if n_atoms == "auto":
        n_atoms = auto_n_atoms(len(tracks))
    if n_atoms > len(tracks):
        raise DataError(
            f"n_atoms={n_atoms} exceeds the number of training tracks ({len(tracks)})")
    if fr is not None:
        bounds = tracks_grid_bounds(fr.tracks(tracks), cell_size)
    else:
        bounds = scene.map.roi if scene is not None else tracks_grid_bounds(tracks, cell_size)
    grid = GridSpec.from_bounds(bounds, cell_size)
    Z = encode_tracks(tracks, grid, dt, activeness, min_speed, fr)
    pieces = encode_tracks(seed_pieces(tracks, init_pieces, seed), grid, dt, activeness,
                           min_speed, fr)
    pieces = pieces[pieces.abs().sum(1) > 0]
    dic = SparseDictionary(DictionaryConfig(
        n_atoms=int(n_atoms), lam=float(lam), max_iter=int(dict_max_iter),
        seed=int(seed))).fit(Z, init_candidates=pieces)
    seg = segment_tracks(tracks, dic.atoms_, dic.codes_, grid, dt,
                         min_length=int(min_segment), min_speed=min_speed, frame=fr)
    return DictionaryStage(tracks, grid, dic, seg)


def fit_patterns(tracks: TrackSet, scene: Scene | None, seg: Segmentation, fs: FeatureSet, *,
                 dt: float, min_speed: float, max_points: int, n_iter: int,
                 heading_prior: bool = False,
                 progress: bool = False) -> dict[tuple[int, int], GPPosterior]:
    """One GP pair per pattern ``(i, j)`` with at least two training samples (on residuals
    from the causal heading with ``heading_prior``)."""
    data = pattern_data(tracks, seg.labels, fs, scene, dt, min_speed, heading_prior)
    cfg = GPConfig(max_points=int(max_points), n_iter=int(n_iter))
    keys = sorted(k for k, (X, _) in data.items() if X.shape[0] >= 2)
    posts = fit_motion_gps([data[k] for k in keys], cfg, progress=progress,
                           desc=f"GP patterns ({fs.name})")
    return dict(zip(keys, posts))


def fit_transition_model(tracks: TrackSet, seg: Segmentation, scene: Scene,
                         support: Mapping[int, list[int]], features: tuple[str, ...],
                         config: Any, seed: int):
    """The Pyro transition model on this segmentation, over the estimator's candidates
    ``support`` (``{k: candidates(k)}``); rows whose target is not a candidate are dropped.
    The context features read ``scene`` (its signals and corners): :meth:`CASNSC.fit` refuses
    a missing scene before any fitting."""
    cfg = config or TransitionModelConfig(seed=int(seed))
    data = transition_dataset(tracks, seg.labels, scene, features=features)
    return BayesianTransitionModel(cfg).fit(data, dict(support), unsupported="drop")



def fit_speed_spread(tracks: TrackSet, *, dt: float, obs_s: float, horizon_s: float
                     ) -> np.ndarray:
    """The constant-velocity model's along-track error per step on the training windows
    whose ground truth does not stop: ``(H,)`` metres per axis
    (:func:`~bayes_casnsc.behaviours.rollouts.along_track_std` of the keep rollout; zeros
    below a few windows).

    A pattern candidate rolled out at the constant-velocity model's speed
    (``rollout_speed="chord"``) shares its speed error, which the GP's heading variance does
    not hold; ``speed_spread="training"`` adds this std to the candidates' in quadrature.
    Stopping windows are the wait behaviour's (strata from the ground truth only).
    """
    from ..behaviours.labels import training_windows
    from ..behaviours.rollouts import along_track_std, keep_paths
    from ..kinematics import chord_velocity

    H = int(round(horizon_s / dt))
    cases = [c for c in training_windows(as_trackset(tracks), obs_s, horizon_s, dt)
             if c.stratum != "stopping"]
    if not cases:
        return np.zeros(H)
    xy = np.stack([c.window.observed.xy for c in cases])  # (N, n, 2)
    fut = np.stack([c.window.future.xy for c in cases])  # (N, H, 2)
    v = chord_velocity(xy, dt)  # (N, 2)
    speed = np.linalg.norm(v, axis=-1, keepdims=True)
    u = np.divide(v, speed, out=np.zeros_like(v), where=speed > 1e-9)
    return along_track_std(keep_paths(xy[:, -1], v, H, dt), fut, u)
