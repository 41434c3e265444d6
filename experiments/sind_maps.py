"""Figures of the SinD maps as the library reads them, to check them at a glance.

For each sample recording: curbs (the corner chains split into ``_l`` / ``_arc`` / ``_r``),
crosswalks labelled with their id, compass arm and governing signal, corners with their
``e_l`` (red) and ``e_r`` (blue) arrows, corner zones (dotted), and all pedestrian tracks
(thin lines). Writes ``OUT_DIR/sind_<recording>_map.png`` (default ``experiments/figures``)
and prints the counts.

    python experiments/sind_maps.py [OUT_DIR] [--write-meta]

``--write-meta`` re-infers each recording's signal association and rewrites
``bayes_casnsc/data/sind_meta/<recording>.json`` (the packaged metadata).

The data root is ``$BAYES_CASNSC_SIND`` (default ``../shared/data/sind`` relative to the
repository root); without data the script says so and exits. With ``CI`` in the environment
(the test suite) it draws at a lower resolution.
"""

import os
import sys
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from bayes_casnsc.data.sind import (  # noqa: E402
    association_document,
    infer_signal_association,
    load_recording,
)
from bayes_casnsc.evaluation.protocols import decision_cases  # noqa: E402
from bayes_casnsc.scene.lanelet import crosswalk_arm_labels  # noqa: E402

SMOKE = "CI" in os.environ
REPO = Path(__file__).resolve().parents[1]
RECORDINGS = ("Chongqing/6_22_NR_1", "Changchun/changchun_pudong_507_009")
METHODS = {
    "6_22_NR_1": (
        "Named pedestrian lights: the recording has four pedestrian lights (P1-P4, columns "
        "'Pedestrian Traffic light 1-4') that switch together in every row (an exclusive "
        "pedestrian phase), so the files cannot tell which one stands at which crosswalk and "
        "the choice does not change any feature. They were matched by "
        "bayes_casnsc.data.sind.infer_signal_association restricted to the pedestrian lights: "
        "every light has the same green fraction at the moments pedestrians step onto a "
        "crosswalk from a sidewalk, and the tie is broken deterministically (least-used light "
        "first, crosswalks in id order), giving one named light per crosswalk (the east "
        "crosswalk, which no track crosses from a sidewalk, gets one too because the "
        "candidates share one timeline)."
    ),
    "changchun_pudong_507_009": (
        "Inferred vehicle-light association: the recording has only two vehicle lights (V1, V2, "
        "'Vehicle Traffic light 1-2', complementary phases) and no pedestrian lights, and the "
        "map has no crosswalks (they are bands beyond the stop lines, see "
        "bayes_casnsc.scene.lanelet). bayes_casnsc.data.sind.infer_signal_association: for "
        "each crosswalk, the moments pedestrians step onto it from a sidewalk (corner zone) to "
        "cross it; for each light the fraction of those moments at which it is green; the "
        "light with the highest fraction governs the crosswalk. Result: the crosswalks across "
        "the east and west arms (pedestrians walking north-south) follow V1, those across the "
        "north and south arms follow V2 (see evidence)."
    ),
}


def data_root() -> Path:
    return Path(os.environ.get("BAYES_CASNSC_SIND", REPO / ".." / "shared" / "data" / "sind"))


def draw(rec, out: Path, dpi: int) -> Path:
    m = rec.scene.map
    arms = crosswalk_arm_labels(m)
    fig, ax = plt.subplots(figsize=(9, 9))
    for tr in rec.tracks:
        ax.plot(tr.xy[:, 0], tr.xy[:, 1], lw=0.5, color="tab:blue", alpha=0.6, zorder=2)
    for cw in m.crosswalks.values():
        p = np.vstack([cw.polygon, cw.polygon[:1]])
        ax.fill(p[:, 0], p[:, 1], facecolor="0.85", edgecolor="0.45", hatch="///", lw=0.6,
                alpha=0.8, zorder=1)
        c = np.asarray(cw.shape.centroid.coords[0])
        ax.text(c[0], c[1], f"{arms[cw.id]}: {cw.id}\nsignal {cw.signal_id}", fontsize=6,
                ha="center", va="center", zorder=5,
                bbox={"facecolor": "white", "alpha": 0.7, "lw": 0})
    for cb in m.curbs.values():
        style = {"color": "#2e8b3a", "lw": 2.0}
        if cb.id.endswith("_arc"):
            style = {"color": "#8b5a2e", "lw": 2.0}
        elif cb.id.startswith("curbstone_"):
            style = {"color": "0.3", "lw": 1.2}
        ax.plot(cb.points[:, 0], cb.points[:, 1], zorder=3, **style)
    for corner in m.corner_list():
        if corner.zone is not None:
            z = np.vstack([corner.zone, corner.zone[:1]])
            ax.plot(z[:, 0], z[:, 1], ls=":", color="k", lw=1.0, zorder=4)
        p = corner.point
        for e, col, lab in ((corner.e_l, "red", "l"), (corner.e_r, "blue", "r")):
            ax.annotate("", p + 6 * e, p, arrowprops={"arrowstyle": "->", "color": col, "lw": 1.5},
                        zorder=6)
            ax.text(*(p + 7 * e), lab, color=col, fontsize=7)
        ax.plot(*p, "ko", ms=3, zorder=6)
        q = p - 2.5 * (corner.e_l + corner.e_r)  # towards the roadway
        ax.text(q[0], q[1], corner.id, fontsize=8, ha="center", va="center", weight="bold")
    x0, y0, x1, y1 = m.roi
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    from matplotlib.lines import Line2D

    ax.legend(handles=[
        Line2D([], [], color="#2e8b3a", lw=2, label="curb, straight part (_l / _r)"),
        Line2D([], [], color="#8b5a2e", lw=2, label="curb, bend (_arc)"),
        Line2D([], [], color="k", ls=":", label="corner zone"),
        Line2D([], [], color="red", label="e_l"), Line2D([], [], color="blue", label="e_r"),
        Line2D([], [], color="tab:blue", lw=0.5, label="pedestrian track"),
    ], loc="upper right", fontsize=7, framealpha=0.9)
    source = rec.association_source
    if source.startswith("file:"):
        source = "file:" + Path(source[5:]).name
    ax.set_title(f"SinD {rec.name}: {len(rec.tracks)} pedestrian tracks, {len(m.corners)} "
                 f"corners, {len(m.crosswalks)} crosswalks\nsignal association: {source}",
                 fontsize=9)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"sind_{rec.name}_map.png"
    fig.savefig(path, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return path


def main(argv: list[str]) -> int:
    write_meta = "--write-meta" in argv
    args = [a for a in argv if a != "--write-meta"]
    out = Path(args[0]) if args else REPO / "experiments" / "figures"
    root = data_root()
    if not root.is_dir():
        print(f"SinD data not found at {root} (set BAYES_CASNSC_SIND); nothing to draw")
        return 0
    try:
        import lanelet2  # noqa: F401
    except ImportError:
        print("lanelet2 is not installed (pip install 'bayes_casnsc[maps]'); nothing to draw")
        return 0
    for rel in RECORDINGS:
        folder = root / rel
        if not folder.is_dir():
            print(f"recording {folder} not found; skipped")
            continue
        if write_meta:
            import json

            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                rec = load_recording(folder, association={})
            assoc, ev = infer_signal_association(rec.tracks, rec.scene.map, rec.scene.signals)
            rec = load_recording(folder, association=assoc)
            doc = association_document(rec, METHODS.get(rec.name, "inferred"), ev)
            meta = REPO / "bayes_casnsc" / "data" / "sind_meta" / f"{rec.name}.json"
            meta.write_text(json.dumps(doc, indent=2) + "\n")
            print(f"wrote {meta}")
        rec = load_recording(folder)
        n_cases = len(decision_cases(rec.tracks, rec.scene))
        path = draw(rec, out, dpi=60 if SMOKE else 150)
        print(f"{rec.name}: {len(rec.tracks)} tracks, {len(rec.scene.map.corners)} corners, "
              f"{len(rec.scene.map.crosswalks)} crosswalks, {n_cases} decision cases, "
              f"association {rec.association} ({rec.association_source}) -> {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
