"""What the turning windows of SinD are: which map-based hypotheses could be right where
constant velocity is wrong.

A predictor beats constant velocity (CVM) on the turning windows only where some candidate of
its set points the right way when CVM's does not. This script counts, on every window of the
project's protocols (SinD: sliding windows of every track; the synthetic intersection: the
decision cases), with the strata from the ground truth (`case_stratum`), how often each
hypothesis built from the observation and the map ends within 40 degrees of the true end point
(the accuracy criterion), next to CVM's heading:

* ``keep``: CVM, the chord velocity of the last 0.5 s;
* ``crossing``: for every crosswalk whose near end lies within reach (the observed speed times
  the horizon), walking to the near end's centre and on along the crosswalk's axis at the
  observed speed; right when any of them is;
* ``curb_align``: the nearest corner's curb direction (``+-e_l``, ``+-e_r``) closest to the
  heading (a pedestrian straightening out along the sidewalk);
* ``any_curb``: any of the four curb directions (a reference, not a hypothesis: four
  directions 90 degrees apart cover 320 of the 360 degrees, so this is near chance).

For each hypothesis and stratum it reports the windows where it is offered, where it is right
and CVM is wrong (what the best possible weighting could gain there) and where CVM is right and
it is offered and wrong (where weight given to it costs), so the counts bound what it can add:
no learned weighting can gain on a window where no candidate points the right way. No model is
fitted; nothing here is tuned.

    python experiments/turning_hypotheses.py [OUT_DIR]

Writes ``OUT_DIR/turning_hypotheses.json`` (copy it to ``experiments/figures/``; `make_readme.py`
renders it). Data root: ``$BAYES_CASNSC_SIND`` or ``../shared/data/sind`` beside the
repository; without it the SinD parts are skipped (said so). ``CI=1``: one recording and the
first 20 tracks of each data set.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from bayes_casnsc.data.spec import load_data_spec
from bayes_casnsc.data.tracks import DEFAULT_DT, DEFAULT_FUTURE_S
from bayes_casnsc.evaluation.protocols import STRATA, decision_cases, sliding_cases
from bayes_casnsc.kinematics import chord_velocity

SMOKE = "CI" in os.environ
REPO = Path(__file__).resolve().parents[1]
RECORDINGS = ("Chongqing/6_22_NR_1", "Changchun/changchun_pudong_507_009")
HYPOTHESES = ("keep", "crossing", "curb_align", "any_curb")
#: The accuracy criterion's angle (degrees).
MAX_ANGLE = 40.0


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (degrees) between two 2-vectors (180 when either is zero)."""
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na < 1e-9 or nb < 1e-9:
        return 180.0
    return float(np.degrees(np.arccos(np.clip(a @ b / (na * nb), -1.0, 1.0))))


def crosswalk_axes(scene) -> list[tuple[np.ndarray, np.ndarray]]:
    """The two ends ``(a, b)`` of each crosswalk's centre line across the road
    (:meth:`~bayes_casnsc.scene.map.Crosswalk.crossing_axis`)."""
    out = []
    for cw in scene.map.crosswalks.values():
        centre, direction, length = cw.crossing_axis()
        out.append((centre - 0.5 * length * direction, centre + 0.5 * length * direction))
    return out


def crossing_ends(p0: np.ndarray, reach: float, axes) -> list[np.ndarray]:
    """End points after walking ``reach`` metres from ``p0`` to each reachable crosswalk's
    near end and on along its axis (stopping at the far end)."""
    ends = []
    for a, b in axes:
        near, far = (a, b) if np.linalg.norm(a - p0) <= np.linalg.norm(b - p0) else (b, a)
        dist = float(np.linalg.norm(near - p0))
        if dist > reach:
            continue
        axis = far - near
        length = float(np.linalg.norm(axis))
        ends.append(near + axis / max(length, 1e-9) * min(reach - dist, length))
    return ends


def window_hits(win, scene, axes, horizon_s: float) -> dict[str, bool] | None:
    """Which hypotheses end within :data:`MAX_ANGLE` of the true end point (``None`` for the
    window: the pedestrian has not moved over the last 0.5 s; for ``crossing``: no
    crosswalk is within reach, so none is offered)."""
    xy = win.observed.xy
    p0, truth = xy[-1], win.future.xy[-1] - xy[-1]
    v = chord_velocity(xy, DEFAULT_DT)
    speed = float(np.linalg.norm(v))
    if speed < 1e-9:
        return None
    corner = scene.map.corner_list()[int(scene.map.nearest_corner(p0[None])[0])]
    curbs = [corner.e_l, -corner.e_l, corner.e_r, -corner.e_r]
    align = min(curbs, key=lambda d: _angle(d, v))
    ends = crossing_ends(p0, speed * horizon_s, axes)
    ok = lambda d: _angle(d, truth) < MAX_ANGLE  # noqa: E731
    return {"keep": ok(v), "crossing": any(ok(e - p0) for e in ends) if ends else None,
            "curb_align": ok(align), "any_curb": any(ok(d) for d in curbs)}


def count(cases, scene, name: str) -> dict:
    """The per-stratum counts of one data set (see the module docstring)."""
    axes = crosswalk_axes(scene)
    strata = {s: {"windows": 0, "tracks": set(), "keep_right": 0,
                  **{h: {"offered": 0, "right": 0, "right_keep_wrong": 0,
                         "wrong_keep_right": 0}
                     for h in HYPOTHESES if h != "keep"}} for s in STRATA}
    slow = 0
    for case in tqdm(cases, desc=name, disable=SMOKE):
        hits = window_hits(case.window, scene, axes, DEFAULT_FUTURE_S)
        if hits is None:
            slow += 1
            continue
        s = strata[case.stratum]
        s["windows"] += 1
        s["tracks"].add(case.track_id)
        s["keep_right"] += hits["keep"]
        for h in HYPOTHESES[1:]:
            if hits[h] is None:
                continue
            s[h]["offered"] += 1
            s[h]["right"] += hits[h]
            s[h]["right_keep_wrong"] += hits[h] and not hits["keep"]
            s[h]["wrong_keep_right"] += hits["keep"] and not hits[h]
    for s in strata.values():
        s["tracks"] = len(s["tracks"])
    return {"name": name, "windows": len(cases), "left_out_still": slow,
            "strata": {k: v for k, v in strata.items() if v["windows"]}}


def datasets(smoke_tracks: int = 20, smoke_sind: bool = True):
    """``(name, protocol, tracks, scene)`` of each data set found: the synthetic Table I data
    (decision protocol) and the SinD recordings (sliding). ``CI=1``: the first
    ``smoke_tracks`` tracks of each, and one recording if ``smoke_sind`` (else none)."""
    def cut(tracks):
        return tracks.subset(tracks.ids[:smoke_tracks]) if SMOKE else tracks

    syn = load_data_spec("synthetic")  # the Table I data: training and test tracks pooled
    yield "synthetic", "decision", cut(syn.tracks), syn.scene
    if SMOKE and not smoke_sind:
        return
    root = Path(os.environ.get("BAYES_CASNSC_SIND", REPO.parent / "shared" / "data" / "sind"))
    if not all((root / r).is_dir() for r in RECORDINGS):
        print(f"SinD recordings not found under {root}; only the synthetic intersection")
        return
    try:
        from bayes_casnsc.data.sind import load_recording
    except ImportError as exc:
        print(f"SinD skipped: {exc}")
        return
    for rec_path in RECORDINGS[:1] if SMOKE else RECORDINGS:
        rec = load_recording(root / rec_path)
        yield f"sind:{rec.name}", "sliding", cut(rec.tracks), rec.scene


def main(argv: list[str]) -> int:
    out = Path(argv[0]) if argv else REPO / "out" / "turning_hypotheses"
    out.mkdir(parents=True, exist_ok=True)
    result = {"max_angle_deg": MAX_ANGLE,
              "horizon_s": DEFAULT_FUTURE_S, "hypotheses": list(HYPOTHESES), "datasets": []}
    for name, protocol, tracks, scene in datasets():
        cases = (decision_cases(tracks, scene) if protocol == "decision"
                 else sliding_cases(tracks))
        entry = count(cases, scene, name)
        entry["protocol"] = protocol
        result["datasets"].append(entry)
        for stratum, s in entry["strata"].items():
            extra = ", ".join(f"{h} +{s[h]['right_keep_wrong']}/-{s[h]['wrong_keep_right']}"
                              for h in HYPOTHESES[1:])
            print(f"{name} {stratum}: {s['windows']} windows ({s['tracks']} tracks), "
                  f"keep right {s['keep_right']}; {extra}")
    (out / "turning_hypotheses.json").write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
