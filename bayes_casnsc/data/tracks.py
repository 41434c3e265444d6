"""Pedestrian tracks: validated containers, resampling and observation/future windows.

A :class:`Track` is one pedestrian's trajectory, ``t : (T,)`` seconds (strictly increasing)
and ``xy : (T, 2)`` metres in the scene frame. A :class:`TrackSet` is an ordered collection
with unique ids. Both are immutable; every transformation returns a new object.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["Track", "TrackSet", "Window", "DEFAULT_DT", "DEFAULT_OBS_S", "DEFAULT_FUTURE_S",
           "piece_ids"]

DEFAULT_DT = 0.1
DEFAULT_OBS_S = 2.5
DEFAULT_FUTURE_S = 5.0


def _as_float_array(value: Any, name: str, track_id: Any) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"track {track_id!r}: {name} must be numeric, got {type(value).__name__}") from exc
    return arr


@dataclass(frozen=True, eq=False)
class Track:
    """One pedestrian trajectory.

    Parameters
    ----------
    track_id : str or int
        Identifier, unique within a :class:`TrackSet`.
    t : (T,) array
        Sample times in seconds, strictly increasing.
    xy : (T, 2) array
        Positions in metres in the scene frame.
    scene_id : str
        Scene the track belongs to (``""`` when unknown).
    labels : (T,) int array, optional
        Ground-truth route-segment id per sample (the simulator sets it; real data has none).
    info : mapping
        Free metadata (route name, true choice probabilities, ...). Not validated.

    Raises
    ------
    ValueError
        On NaN/inf values, wrong shapes, fewer than two samples, or non-increasing times.
    """

    track_id: Any
    t: np.ndarray
    xy: np.ndarray
    scene_id: str = ""
    labels: np.ndarray | None = None
    info: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        tid = self.track_id
        t = _as_float_array(self.t, "t", tid)
        xy = _as_float_array(self.xy, "xy", tid)
        if t.ndim != 1:
            raise ValueError(f"track {tid!r}: t must have shape (T,), got {t.shape}")
        if xy.ndim != 2 or xy.shape[1] != 2:
            raise ValueError(f"track {tid!r}: xy must have shape (T, 2), got {xy.shape}")
        if xy.shape[0] != t.shape[0]:
            raise ValueError(
                f"track {tid!r}: t has {t.shape[0]} samples but xy has {xy.shape[0]}"
            )
        if t.shape[0] < 2:
            raise ValueError(f"track {tid!r}: needs at least 2 samples, got {t.shape[0]}")
        if not np.all(np.isfinite(t)):
            bad = int(np.flatnonzero(~np.isfinite(t))[0])
            raise ValueError(f"track {tid!r}: t has a non-finite value {t[bad]} at index {bad}")
        if not np.all(np.isfinite(xy)):
            bad = int(np.flatnonzero(~np.isfinite(xy).all(axis=1))[0])
            raise ValueError(
                f"track {tid!r}: xy has a non-finite value {xy[bad].tolist()} at index {bad}"
            )
        dt = np.diff(t)
        if np.any(dt <= 0):
            bad = int(np.flatnonzero(dt <= 0)[0])
            kind = "duplicate" if dt[bad] == 0 else "decreasing"
            raise ValueError(
                f"track {tid!r}: times must be strictly increasing, found {kind} times "
                f"{t[bad]} -> {t[bad + 1]} at index {bad + 1}"
            )
        labels = self.labels
        if labels is not None:
            labels = np.asarray(labels)
            if labels.shape != t.shape:
                raise ValueError(
                    f"track {tid!r}: labels must have shape {t.shape}, got {labels.shape}"
                )
            labels = labels.astype(np.int64)
            labels.setflags(write=False)
        t = t.copy()
        xy = xy.copy()
        t.setflags(write=False)
        xy.setflags(write=False)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "xy", xy)
        object.__setattr__(self, "labels", labels)
        object.__setattr__(self, "info", dict(self.info))

    # ------------------------------------------------------------------ basic properties
    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def duration(self) -> float:
        """Time span ``t[-1] - t[0]`` in seconds."""
        return float(self.t[-1] - self.t[0])

    def velocity(self) -> np.ndarray:
        """Finite-difference velocity ``(T, 2)`` in m/s (central differences, one-sided at ends)."""
        return np.gradient(self.xy, self.t, axis=0)

    def replace(self, **changes: Any) -> Track:
        """Return a copy with some fields replaced."""
        fields = dict(
            track_id=self.track_id, t=self.t, xy=self.xy, scene_id=self.scene_id,
            labels=self.labels, info=self.info,
        )
        fields.update(changes)
        return Track(**fields)

    # ------------------------------------------------------------------ resampling
    def resample(self, dt: float = DEFAULT_DT) -> Track:
        """Resample to a uniform grid of step ``dt`` by linear interpolation.

        The new times start at ``t[0]`` and stop at the last multiple of ``dt`` not after
        ``t[-1]`` (a tolerance of ``1e-9 s`` absorbs rounding). Labels take the value of the
        nearest original sample.

        Returns
        -------
        Track
            With ``t : (T',)`` uniformly spaced and ``xy : (T', 2)``.
        """
        if not isinstance(dt, (int, float)) or isinstance(dt, bool):
            raise TypeError(f"dt must be a number, got {type(dt).__name__}")
        if not np.isfinite(dt) or dt <= 0:
            raise ValueError(f"dt must be a positive finite number of seconds, got {dt}")
        n = int(np.floor(self.duration / dt + 1e-9)) + 1
        if n < 2:
            raise ValueError(
                f"track {self.track_id!r}: duration {self.duration:.3f} s is shorter than dt={dt}"
            )
        t_new = self.t[0] + dt * np.arange(n)
        xy_new = np.stack(
            [np.interp(t_new, self.t, self.xy[:, 0]), np.interp(t_new, self.t, self.xy[:, 1])],
            axis=1,
        )  # (T', 2)
        labels = None
        if self.labels is not None:
            idx = np.clip(np.searchsorted(self.t, t_new), 1, len(self.t) - 1)
            left_closer = (t_new - self.t[idx - 1]) <= (self.t[idx] - t_new)
            labels = self.labels[np.where(left_closer, idx - 1, idx)]
        return self.replace(t=t_new, xy=xy_new, labels=labels)

    def is_uniform(self, dt: float, rtol: float = 1e-6) -> bool:
        """True when the sampling step equals ``dt`` everywhere."""
        return bool(np.allclose(np.diff(self.t), dt, rtol=rtol, atol=1e-9))

    # ------------------------------------------------------------------ windows
    def slice_time(self, t0: float, t1: float) -> Track:
        """Samples with ``t0 <= t <= t1`` (with a 1e-9 s tolerance), as a new Track."""
        keep = (self.t >= t0 - 1e-9) & (self.t <= t1 + 1e-9)
        if keep.sum() < 2:
            raise ValueError(
                f"track {self.track_id!r}: fewer than 2 samples in [{t0:.3f}, {t1:.3f}] s "
                f"(track spans [{self.t[0]:.3f}, {self.t[-1]:.3f}] s)"
            )
        labels = None if self.labels is None else self.labels[keep]
        return self.replace(t=self.t[keep], xy=self.xy[keep], labels=labels)

    def window(
        self,
        t_now: float,
        obs_s: float = DEFAULT_OBS_S,
        future_s: float = DEFAULT_FUTURE_S,
        dt: float = DEFAULT_DT,
    ) -> Window:
        """Split around ``t_now`` into an observed part ``[t_now - obs_s, t_now]`` and a
        future part ``(t_now, t_now + future_s]``.

        The track must be uniformly sampled at ``dt`` (call :meth:`resample` first).

        Raises
        ------
        ValueError
            When the track does not cover the whole window.
        """
        for name, v in (("obs_s", obs_s), ("future_s", future_s)):
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"{name} must be a positive number of seconds, got {v}")
        if not self.is_uniform(dt):
            raise ValueError(
                f"track {self.track_id!r}: not sampled uniformly at dt={dt}; call resample({dt})"
            )
        if t_now - obs_s < self.t[0] - 1e-6 or t_now + future_s > self.t[-1] + 1e-6:
            raise ValueError(
                f"track {self.track_id!r}: window [{t_now - obs_s:.2f}, {t_now + future_s:.2f}] s "
                f"is not covered by the track [{self.t[0]:.2f}, {self.t[-1]:.2f}] s"
            )
        i_now = int(np.argmin(np.abs(self.t - t_now)))
        n_obs = int(round(obs_s / dt))
        n_fut = int(round(future_s / dt))
        if i_now - n_obs < 0 or i_now + n_fut >= len(self):
            raise ValueError(
                f"track {self.track_id!r}: not enough samples around t_now={t_now:.2f} s "
                f"(need {n_obs} before and {n_fut} after)"
            )
        sl_obs = slice(i_now - n_obs, i_now + 1)
        sl_fut = slice(i_now + 1, i_now + n_fut + 1)
        lab = self.labels
        observed = self.replace(
            t=self.t[sl_obs], xy=self.xy[sl_obs], labels=None if lab is None else lab[sl_obs]
        )
        future = self.replace(
            t=self.t[sl_fut], xy=self.xy[sl_fut], labels=None if lab is None else lab[sl_fut]
        )
        return Window(observed=observed, future=future, t_now=float(self.t[i_now]))


@dataclass(frozen=True)
class Window:
    """An observation/future split of one track.

    Attributes
    ----------
    observed : Track
        ``obs_s / dt + 1`` samples ending at ``t_now`` (inclusive).
    future : Track
        ``future_s / dt`` samples after ``t_now``.
    t_now : float
        Prediction time in seconds.
    """

    observed: Track
    future: Track
    t_now: float


class TrackSet(Sequence[Track]):
    """An ordered, immutable collection of tracks with unique ids.

    Parameters
    ----------
    tracks : iterable of Track
    """

    def __init__(self, tracks: Iterable[Track] = ()):
        tracks = tuple(tracks)
        seen: set = set()
        for tr in tracks:
            if not isinstance(tr, Track):
                raise TypeError(f"TrackSet holds Track objects, got {type(tr).__name__}")
            if tr.track_id in seen:
                raise ValueError(f"duplicate track id {tr.track_id!r} in TrackSet")
            seen.add(tr.track_id)
        self._tracks = tracks
        self._index = {tr.track_id: i for i, tr in enumerate(tracks)}

    def __len__(self) -> int:
        return len(self._tracks)

    def __getitem__(self, i):  # type: ignore[override]
        if isinstance(i, slice):
            return TrackSet(self._tracks[i])
        return self._tracks[i]

    def __iter__(self) -> Iterator[Track]:
        return iter(self._tracks)

    def __repr__(self) -> str:
        return f"TrackSet(n={len(self)})"

    @property
    def ids(self) -> list:
        """Track ids in order."""
        return [tr.track_id for tr in self._tracks]

    def by_id(self, track_id: Any) -> Track:
        """The track with this id (``KeyError`` naming it when absent)."""
        try:
            return self._tracks[self._index[track_id]]
        except KeyError:
            raise KeyError(f"no track with id {track_id!r}") from None

    def subset(self, ids: Iterable[Any]) -> TrackSet:
        """Tracks with the given ids, in the given order."""
        return TrackSet(self.by_id(i) for i in ids)

    def resample(self, dt: float = DEFAULT_DT) -> TrackSet:
        """Every track resampled to ``dt`` (see :meth:`Track.resample`)."""
        return TrackSet(tr.resample(dt) for tr in self._tracks)

    def concat(self, other: TrackSet) -> TrackSet:
        """This set followed by ``other`` (ids must stay unique)."""
        return TrackSet((*self._tracks, *other))

    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, ymin, xmax, ymax)`` over all samples."""
        if not self._tracks:
            raise ValueError("bounds of an empty TrackSet")
        xy = np.concatenate([tr.xy for tr in self._tracks])
        return (float(xy[:, 0].min()), float(xy[:, 1].min()), float(xy[:, 0].max()),
                float(xy[:, 1].max()))


def as_trackset(tracks: Any, name: str = "tracks") -> TrackSet:
    """Coerce a Track, a TrackSet or an iterable of Tracks to a TrackSet (TypeError otherwise)."""
    if isinstance(tracks, TrackSet):
        return tracks
    if isinstance(tracks, Track):
        return TrackSet([tracks])
    if isinstance(tracks, (str, bytes)) or not isinstance(tracks, Iterable):
        raise TypeError(f"{name} must be a TrackSet or a list of Track, got {type(tracks).__name__}")
    return TrackSet(tracks)


def piece_ids(tid: str, n: int) -> list[str]:
    """The ids of the ``n`` pieces of track ``tid`` cut at gaps: ``tid`` itself for one
    piece, ``tid_a, tid_b, ...`` for up to 26, ``tid_1, tid_2, ...`` beyond."""
    if n == 1:
        return [tid]
    letters = "abcdefghijklmnopqrstuvwxyz"
    return [f"{tid}_{letters[k]}" if n <= 26 else f"{tid}_{k + 1}" for k in range(n)]
