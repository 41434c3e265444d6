"""Data specs of the command line: ``synthetic``, ``synthetic:seed=N``, ``csv:FILE``,
``sind:PATH`` (a SinD recording folder, the city's lanelet2 map in its parent folder; see
:mod:`bayes_casnsc.data.sind`) and ``ethucy:FILE|DIR[,fps=F]`` (the ETH/UCY benchmarks'
``frame ped_id x y`` text files, :mod:`bayes_casnsc.data.ethucy`; no scene).

For the synthetic intersection the evaluation pool is the simulator's training set (218
tracks, as in the paper) plus its test set (55 tracks): with 5-fold track-level CV every fold
trains on about 218 tracks and tests on about 55.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..scene.scene import Scene
from .io import read_scene_json, read_tracks_csv
from .tracks import TrackSet

__all__ = ["LoadedData", "load_data_spec"]


@dataclass(frozen=True)
class LoadedData:
    """Tracks, the scene (or None), a display name and, where the source defines one, the ids
    of its training split (the simulator's 218 training tracks)."""

    tracks: TrackSet
    scene: Scene | None
    name: str
    train_ids: list | None = None


def _parse_options(text: str, spec: str) -> dict[str, str]:
    out = {}
    for part in filter(None, text.split(",")):
        if "=" not in part:
            raise ValueError(f"data spec {spec!r}: expected key=value, got {part!r}")
        k, v = part.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def load_data_spec(spec: str, scene_path: str | None = None, quick: bool = False,
                   time_unit: str = "s") -> LoadedData:
    """Load a data spec.

    Parameters
    ----------
    spec : ``synthetic`` | ``synthetic:seed=N[,n_train=N,n_test=N]`` | ``csv:FILE`` |
        ``sind:PATH`` (all pedestrian tracks of the recording; ``quick`` has no effect) |
        ``ethucy:FILE|DIR[,fps=F]``
    scene_path : optional scene JSON for ``csv:`` data
    quick : smaller synthetic pool (90 + 30 tracks) for quick runs
    time_unit : the unit of a ``csv:`` file's ``t`` column (``"s"`` or ``"ms"``)
    """
    if not isinstance(spec, str) or not spec:
        raise ValueError(f"data spec must be a non-empty string, got {spec!r}")
    kind, _, rest = spec.partition(":")
    if kind == "synthetic":
        from .synthetic import make_dataset

        opts = _parse_options(rest, spec)
        unknown = set(opts) - {"seed", "n_train", "n_test"}
        if unknown:
            raise ValueError(f"data spec {spec!r}: unknown option(s) {sorted(unknown)}")
        try:
            seed = int(opts.get("seed", 0))
            n_train = int(opts.get("n_train", 90 if quick else 218))
            n_test = int(opts.get("n_test", 30 if quick else 55))
        except ValueError:
            raise ValueError(f"data spec {spec!r}: seed, n_train and n_test must be integers") from None
        ds = make_dataset(seed=seed, n_train=n_train, n_test=n_test)
        name = f"synthetic:seed={seed}" + (",quick" if quick else "")
        return LoadedData(ds.train.concat(ds.test), ds.scene, name, train_ids=ds.train.ids)
    if kind == "csv":
        if not rest:
            raise ValueError("data spec 'csv:' needs a file: csv:PATH")
        tracks = read_tracks_csv(rest, time_unit=time_unit)
        scene = read_scene_json(scene_path) if scene_path else None
        return LoadedData(tracks, scene, f"csv:{Path(rest).name}")
    if kind == "sind":
        if not rest:
            raise ValueError("data spec 'sind:' needs a recording folder: sind:PATH")
        from .sind import load_recording

        rec = load_recording(rest)
        return LoadedData(rec.tracks, rec.scene, f"sind:{rec.name}")
    if kind == "ethucy":
        target, _, opts_text = rest.partition(",")
        if not target:
            raise ValueError("data spec 'ethucy:' needs a file or folder: ethucy:PATH[,fps=F]")
        opts = _parse_options(opts_text, spec)
        if set(opts) - {"fps"}:
            raise ValueError(f"data spec {spec!r}: unknown option(s) {sorted(set(opts) - {'fps'})}")
        try:
            fps = float(opts["fps"]) if "fps" in opts else None
        except ValueError:
            raise ValueError(f"data spec {spec!r}: fps must be a number") from None
        from .ethucy import read_ethucy

        tracks, _ = read_ethucy(target, fps=fps)
        return LoadedData(tracks, None, f"ethucy:{Path(target).name}")
    raise ValueError(
        f"unknown data spec {spec!r}; expected synthetic, synthetic:seed=N, csv:FILE, "
        "sind:PATH or ethucy:PATH[,fps=F]"
    )
