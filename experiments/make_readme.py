"""Generate ``experiments/README.md`` from the result files.

Every measured number is read from ``experiments/results/*.json`` (the Table I files of
``bayes-casnsc reproduce`` and the experiment scripts, ``bench.json``) or the notes in
``experiments/figures/``. The tables are computed here; the prose is in
``experiments/templates/*.md.j2`` (Jinja2, ``StrictUndefined``), where every number a sentence
quotes is a context value: a missing one fails the generation (and ``--check``) by name. Only
rows that hold for the current defaults are shown (:func:`current_rows`); the output is a pure
function of the inputs (sorted reads, fixed precision).

    python experiments/make_readme.py            # write experiments/README.md
    python experiments/make_readme.py --check    # exit 1 if the file differs from the output
    python experiments/make_readme.py --results DIR --figures DIR --out FILE

Only the standard library and Jinja2 are used (no import of ``bayes_casnsc``).
"""

from __future__ import annotations

import argparse
import difflib
import json
import re
import sys
from pathlib import Path
from typing import Any

import jinja2

HERE = Path(__file__).resolve().parent
DEFAULT_RESULTS = HERE / "results"
DEFAULT_FIGURES = HERE / "figures"
DEFAULT_OUT = HERE / "README.md"
TEMPLATES = HERE / "templates"
SCRIPT = "experiments/make_readme.py"

# Links in the generated file are relative to experiments/README.md.
RESULTS_LINK = "results"
FIGURES_LINK = "figures"

CITY = {"6_22_NR_1": "Chongqing", "changchun_pudong_507_009": "Changchun"}
RECORDINGS = ("6_22_NR_1", "changchun_pudong_507_009")
SIND_PATH = {"6_22_NR_1": "Chongqing/6_22_NR_1",
             "changchun_pudong_507_009": "Changchun/changchun_pudong_507_009"}

# (key, header, decimals) of a Table I row; every row must carry these.
METRICS = [("accuracy_pct", "Accuracy (%)", 1), ("mhd_m", "MHD (m)", 2),
           ("auc_m2", "AUC (m²)", 1), ("ade_m", "ADE (m)", 2), ("fde_m", "FDE (m)", 2),
           ("nll", "NLL", 2), ("brier", "Brier", 3), ("ece", "ECE", 3)]
REQUIRED_TOP = {"dataset": str, "protocol": str, "n_cases": int, "folds": int, "seed": int,
                "rows": list}
BENCH_REQUIRED = ("predict_single_ms", "predict_batch_ms_per_ped", "fit_s", "device",
                  "threads", "dtype")

#: The evaluation's definitions that the prose states (``bayes_casnsc/evaluation``: the
#: protocols, strata and metrics); definitions of the measurement, not measured values.
DEFINITIONS = {"obs_s": 2.5, "horizon_s": 5, "angle_deg": 40, "stop_speed": 0.3,
               "turn_deg": 30, "ci_pct": 95, "min_std_m": 0.1, "ece_bins": 10, "auc_min_pct": 1,
               "cvm_std": "0.05 + 0.3 t", "chord_s": 0.5, "intent_floor": "1e-3",
               "coverage_levels": "50, 80 and 95", "coverage_steps": "1 to 5 s",
               "spatial_samples": 1000, "merge_level_pct": 95, "coverage_tol_pts": 5,
               "intent_ece_target": 0.05}

#: Short names of the result files in the templates.
FILES = {"syn": "synthetic_table1.json", "oracle": "oracle_synthetic_decision.json",
         "tsyn": "transfer_synthetic.json", "abl_syn": "ablation_synthetic_decision.json"}
for _k, _rec in zip(("cq", "cc"), RECORDINGS):
    FILES[_k] = f"sind_{_rec}_sliding.json"
    FILES[f"{_k}_dec"] = f"sind_{_rec}_decision.json"
    FILES[f"abl_{_k}"] = f"ablation_{_rec}_sliding.json"
    FILES[f"pool_{_k}"] = f"pooled_{_rec}_sliding.json"
FILES["cq2cc"] = f"transfer_{RECORDINGS[0]}_to_{RECORDINGS[1]}_sliding.json"
FILES["cc2cq"] = f"transfer_{RECORDINGS[1]}_to_{RECORDINGS[0]}_sliding.json"
#: How the tables that gather several files name each.
LABELS = {"syn": "synthetic", "cq": "Chongqing", "cc": "Changchun", "cq_dec": "Chongqing",
          "cc_dec": "Changchun", "cq2cc": "Chongqing → Changchun",
          "cc2cq": "Changchun → Chongqing", "tsyn": "synthetic → second geometry"}

_REPRODUCE = "bayes-casnsc reproduce --data {data} --protocol {prot} --out out"
#: The command that writes each file (``table1.json`` of the folder, copied under this name).
COMMANDS = {
    "synthetic_table1.json": _REPRODUCE.format(data="synthetic", prot="decision") + " --jobs 2",
    "oracle_synthetic_decision.json": "python experiments/oracle_synthetic.py out",
    "transfer_synthetic.json": "python experiments/transfer_synthetic.py out",
    "bench.json": "bayes-casnsc bench --threads 2 --json bench.json",
    "synthetic_calibration.json": "python experiments/calibration.py out",
    "sharpness.json": "python experiments/sharpness.py out",
    "turning_hypotheses.json": "python experiments/turning_hypotheses.py out",
    "compile_rollout.json": "python experiments/compile_rollout.py out",
    "transition_posterior.md": "python experiments/transition_posterior.py",
    "transition_context_effect.png": "python experiments/transition_posterior.py",
    "transition_inference.md": "python experiments/transition_posterior.py --measure",
}
COMMANDS["synthetic_atoms.png"] = COMMANDS["synthetic_table1.json"]  # its atoms.png
for _rec in RECORDINGS:
    for _prot in ("decision", "sliding"):
        COMMANDS[f"sind_{_rec}_{_prot}.json"] = _REPRODUCE.format(
            data=f"sind:../shared/data/sind/{SIND_PATH[_rec]}", prot="decision|sliding")
    COMMANDS[f"ablation_{_rec}_sliding.json"] = "python experiments/ablation.py out"
    COMMANDS[f"pooled_{_rec}_sliding.json"] = "python experiments/pooled_sind.py out"
    COMMANDS[f"sind_{_rec}_map.png"] = "python experiments/sind_maps.py"
COMMANDS["ablation_synthetic_decision.json"] = "python experiments/ablation.py out"
for _k in ("cq2cc", "cc2cq"):
    COMMANDS[FILES[_k]] = "python experiments/transfer_sind.py out"


class ResultsError(Exception):
    """A result file is missing, unreadable or not in the expected shape."""


class MissingValue(ResultsError):
    """A value the text or a table needs is absent (or was measured with other defaults)."""


# ---------------------------------------------------------------------------------------------
# loading and validation


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        kind = "not valid JSON" if isinstance(exc, json.JSONDecodeError) else "cannot read"
        raise ResultsError(f"{path}: {kind}: {exc}") from None


def _check_row(path: Path, row: Any, where: str) -> None:
    if not isinstance(row, dict):
        raise ResultsError(f"{path}: {where} is not an object")
    if not isinstance(row.get("method"), str):
        raise ResultsError(f"{path}: {where} has no string 'method'")
    if not isinstance(row.get("n_cases"), int):
        raise ResultsError(f"{path}: {where} ({row['method']}) has no integer 'n_cases'")
    for key, _, _ in METRICS:
        if not _is_num(row.get(key)):
            raise ResultsError(f"{path}: {where} ({row['method']}) has no number {key!r}")
    ci = row.get("ci95", {})
    if not isinstance(ci, dict):
        raise ResultsError(f"{path}: {where} ({row['method']}): 'ci95' is not an object")
    for key, val in ci.items():
        if not (isinstance(val, list) and len(val) == 2 and all(_is_num(x) for x in val)):
            raise ResultsError(f"{path}: {where} ({row['method']}): ci95[{key!r}] is not a "
                               "pair of numbers")


def check_table(path: Path, data: Any) -> dict:
    """Validate a Table I file (the results contract of ``EvaluationResult.table``)."""
    if not isinstance(data, dict):
        raise ResultsError(f"{path}: expected a JSON object with keys {sorted(REQUIRED_TOP)}")
    for key, typ in REQUIRED_TOP.items():
        if not isinstance(data.get(key), typ) or isinstance(data.get(key), bool):
            raise ResultsError(f"{path}: missing or mistyped key {key!r} (expected "
                               f"{typ.__name__})")
    if not data["rows"]:
        raise ResultsError(f"{path}: 'rows' is empty")
    for i, row in enumerate(data["rows"]):
        _check_row(path, row, f"rows[{i}]")
        strata = row.get("strata", {})
        if not isinstance(strata, dict):
            raise ResultsError(f"{path}: rows[{i}]: 'strata' is not an object")
        for name, srow in strata.items():
            _check_row(path, srow, f"rows[{i}].strata[{name!r}]")
    return data


def check_bench(path: Path, data: Any, required: tuple[str, ...] = BENCH_REQUIRED) -> dict:
    """A JSON object of ``required`` keys whose leaves are numbers, strings or None."""
    if not isinstance(data, dict):
        raise ResultsError(f"{path}: expected a JSON object")
    for key in required:
        if key not in data:
            raise ResultsError(f"{path}: missing key {key!r}")

    def leaves(val: Any, where: str) -> None:
        items = (val.items() if isinstance(val, dict) else
                 enumerate(val) if isinstance(val, list) else None)
        if items is not None:
            for sub, v in items:
                leaves(v, f"{where}.{sub}" if isinstance(val, dict) else f"{where}[{sub}]")
        elif not (_is_num(val) or isinstance(val, (str, bool)) or val is None):
            raise ResultsError(f"{path}: {where} is not a number, string or object")

    for key, val in data.items():
        leaves(val, key)
    return data


#: The notes of ``figures/`` that are read, with the keys each must have.
FIGURE_NOTES = {"synthetic_calibration.json": ("rows",), "sharpness.json": ("rows", "method"),
                "turning_hypotheses.json": ("datasets", "hypotheses"),
                "compile_rollout.json": ("H", "eager", "torch")}


def load_inputs(results: Path, figures: Path) -> dict:
    """Every input, validated: ``{"tables": {name: data}, "bench": ..., "notes": {name: data},
    "posterior_md": text or None, "figures": [names]}``."""
    if not results.is_dir():
        raise ResultsError(f"{results}: no such results folder")
    paths = sorted(results.glob("*.json"))
    if not paths:
        raise ResultsError(f"{results}: no *.json result files")
    tables, bench = {}, None
    for p in paths:
        data = _read_json(p)
        if p.name == "bench.json":
            bench = check_bench(p, data)
        else:
            tables[p.name] = check_table(p, data)
    notes = {name: check_bench(figures / name, _read_json(figures / name), keys)
             for name, keys in FIGURE_NOTES.items() if (figures / name).is_file()}
    post = figures / "transition_posterior.md"
    figure_files = sorted(p.name for p in figures.iterdir() if p.is_file()) \
        if figures.is_dir() else []
    return {"tables": tables, "bench": bench, "notes": notes, "figures": figure_files,
            "posterior_md": post.read_text(encoding="utf-8") if post.is_file() else None}


# ---------------------------------------------------------------------------------------------
# which rows hold for the current defaults


#: The estimator's default changes, oldest first: the ``defaults`` stamp of the rows measured
#: after each (``experiments/ablation.py: DEFAULTS``; rows without one predate the first), and
#: the rows that the change does not reach (they set what it changed, or do not read it).
DEFAULT_CHANGES = (
    ("2026-12-17: behaviour_context chosen on the labelled windows",
     ("CVM", "Oracle", "ASNSC", "CASNSC-3", "ASNSC-CV", "B-CASNSC-3 -behaviours",
      "B-CASNSC-3 motion-only behaviours", "B-CASNSC-3 corner behaviour context")),
    ("2026-12-17: rollout_speed and speed_spread chosen on the inner split",
     ("CVM", "Oracle", "ASNSC", "CASNSC-3", "ASNSC-CV", "B-CASNSC-3 mean speed",
      "B-CASNSC-3 chord speed", "B-CASNSC-3 chord speed spread",
      "B-CASNSC-3 chord speed observed spread", "B-CASNSC-3 auto speed observed spread")),
)
LATEST = DEFAULT_CHANGES[-1][0]

#: Files written before the first change and not rerun, with the rows of theirs that still
#: hold: the paper's models, which no change since reaches on the synthetic tracks (their
#: rows of the calibration run equal today's Table I). Their strata used an earlier rule, so
#: only all cases are shown. Files listed with no rows are left out.
EARLIER = {"transfer_synthetic.json": ("CVM", "Oracle", "ASNSC", "CASNSC-3"),
           "synthetic_calibration.json": ("CVM", "ASNSC", "CASNSC-3"),
           "synthetic_calibration_table1.json": ()}
EARLIER.update({f"prior_mean_{rec}_sliding.json": () for rec in RECORDINGS})
#: The SinD transfer files: their ``B-CASNSC-3`` row was rerun with today's defaults, their
#: variants without a stamp were measured after the first change.
VARIANTS_AFTER_FIRST = (FILES["cq2cc"], FILES["cc2cq"])


def current_row(row: dict, now: str | None) -> bool:
    """Whether an ablation ``row`` holds for the defaults ``now``: measured with them, or
    with earlier ones that no later change (:data:`DEFAULT_CHANGES`) reaches."""
    stamps = [c[0] for c in DEFAULT_CHANGES]
    had = row.get("defaults")
    if had == now:
        return True
    start = stamps.index(had) + 1 if had in stamps else 0
    end = stamps.index(now) + 1 if now in stamps else len(stamps)
    return all(row["method"] in DEFAULT_CHANGES[i][1] for i in range(start, end))


def unstamped(name: str, method: str) -> str | None:
    """The defaults that a row of file ``name`` without a ``defaults`` stamp was measured
    with: the ablation's predate the first change, the SinD transfers' variants followed it,
    every other file (not in :data:`EARLIER`) was written with today's."""
    if name.startswith("ablation_"):
        return None
    if name in VARIANTS_AFTER_FIRST and method.startswith("B-CASNSC-3 "):
        return DEFAULT_CHANGES[0][0]
    return LATEST


def current_rows(name: str, data: dict) -> dict:
    """``data`` with only the rows that hold for today's defaults (:func:`current_row`)."""
    if name in EARLIER:
        rows = [{k: v for k, v in r.items() if k != "strata"} for r in data["rows"]
                if r["method"] in EARLIER[name]]
    else:
        rows = [r for r in data["rows"] if current_row(
            {"defaults": unstamped(name, r["method"]), **r}, LATEST)]
    return {**data, "rows": rows}


# ---------------------------------------------------------------------------------------------
# formatting


def num(v: float, nd: int) -> str:
    s = f"{v:.{nd}f}"
    if s.startswith("-") and float(s) == 0.0:
        s = s[1:]
    return s


def signed(v: float, nd: int) -> str:
    return f"{round(v, nd) + 0.0:+.{nd}f}"  # + 0.0: no "-0.00"


def paired(p: Any, nd: int = 1) -> str:
    """A paired difference ``{"diff", "ci95"}`` as ``+d [+lo, +hi]``."""
    p = unwrap(p)
    return f"{signed(p['diff'], nd)} [{signed(p['ci95'][0], nd)}, {signed(p['ci95'][1], nd)}]"


def verdict(p: Any) -> str:
    """Whether a paired interval excludes zero, in words."""
    lo, hi = (round(x, 2) for x in unwrap(p)["ci95"])
    return ("a gain whose interval excludes zero" if lo > 0 else
            "a loss whose interval excludes zero" if hi < 0 else
            "no difference on any window" if lo == hi == 0 else "an interval that includes zero")


def cell(row: dict, key: str, nd: int, ci: bool = True) -> str:
    v = row.get(key)
    if not _is_num(v):
        return "–"
    pair = row.get("ci95", {}).get(key) if ci else None
    return num(v, nd) + (f" [{num(pair[0], nd)}, {num(pair[1], nd)}]" if pair else "")


def md_table(header: list[str], rows: list[list[str]]) -> str:
    return "\n".join(["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header)
                      + "|"] + ["| " + " | ".join(r) + " |" for r in rows])


def unwrap(v: Any) -> Any:
    return v.value if isinstance(v, View) else v


def need(v: View) -> Any:
    """The value of a view; a file that is not there names itself."""
    if isinstance(v, Absent):
        raise MissingValue(f"{v.path} (missing)")
    return v.value


# ---------------------------------------------------------------------------------------------
# the template context: values that name themselves when missing


class View:
    """A JSON value in the template context. A missing key raises :class:`MissingValue` with
    its path; numbers and strings come back as themselves, objects and lists as views."""

    def __init__(self, value: Any, path: str):
        self.value, self.path = value, path

    def _child(self, key: Any) -> Any:
        v = self.value
        if isinstance(v, dict) and key in v:
            found = v[key]
        elif isinstance(v, list) and isinstance(key, int) and -len(v) <= key < len(v):
            found = v[key]
        else:
            raise MissingValue(f"{self.path} › {key}")
        if isinstance(found, (dict, list)):
            return View(found, f"{self.path} › {key}")
        return found

    def __getattr__(self, key: str) -> Any:
        if key.startswith("_"):
            raise AttributeError(key)
        return self._child(key)

    def __getitem__(self, key: Any) -> Any:
        return self._child(key)

    def __iter__(self):
        return (self._child(i) for i in range(len(self.value))) \
            if isinstance(self.value, list) else iter(self.value)

    def __len__(self) -> int:
        return len(self.value)


class TableView(View):
    """A Table I file: ``t["B-CASNSC-3"]`` is that row (current rows only), ``t.n_cases``
    and the other top-level keys as in the file."""

    def _child(self, key: Any) -> Any:
        for r in self.value["rows"]:
            if r["method"] == key:
                return View(r, f"{self.path} › {key}")
        if key in self.value and key != "rows":
            return super()._child(key)
        raise MissingValue(f"{self.path}: no row {key!r} measured with today's defaults")


class Absent(View):
    """A file that is not there: any value read from it names the file."""

    def _child(self, key: Any) -> Any:
        raise MissingValue(f"{self.path} (missing)")


class Files(View):
    """The result files by short name (:data:`FILES`); a missing file names itself."""

    def _child(self, key: Any) -> Any:
        if key not in self.value:
            raise MissingValue(f"results/{FILES.get(key, key)} (missing)")
        return self.value[key]


# ---------------------------------------------------------------------------------------------
# tables


#: Column codes of :func:`table`: (header, key, decimals, stratum); a trailing ``*`` adds the
#: 95% interval, a leading ``d`` / ``B``: the paired difference against CVM / the base rates.
COLUMNS = {"acc": ("Accuracy (%)", "accuracy_pct", 1, None),
           "straight": ("straight (%)", "accuracy_pct", 1, "straight"),
           "turning": ("turning (%)", "accuracy_pct", 1, "turning"),
           "stopping": ("stopping (%)", "accuracy_pct", 1, "stopping"),
           "mhd": ("MHD (m)", "mhd_m", 2, None), "auc": ("AUC (m²)", "auc_m2", 1, None),
           "ade": ("ADE (m)", "ade_m", 2, None), "fde": ("FDE (m)", "fde_m", 2, None),
           "fde3": ("FDE (m)", "fde_m", 3, None), "nll": ("NLL", "nll", 2, None),
           "brier": ("Brier", "brier", 3, None), "ece": ("ECE", "ece", 3, None),
           "time": ("Time (ms)", "time_s", 1, None), "fit": ("fit (s)", "fit_time_s", 0, None),
           "dacc": ("Δ acc. vs CVM", "accuracy_pct", 1, None),
           "dturning": ("Δ turning vs CVM", "accuracy_pct", 1, "turning"),
           "dfde": ("Δ FDE vs CVM (m)", "fde_m", 3, None),
           **{code: (head, key, 3, None) for code, head, key in (
               ("ils", "Intent log score", "intent_log_score"),
               ("ibr", "Intent Brier", "intent_brier"), ("iece", "Intent ECE", "intent_ece"),
               ("cov80", "Cover. 80%", "coverage_80"), ("cov95", "Cover. 95%", "coverage_95"),
               ("es", "Energy score (m)", "energy_score"), ("ecem", "ECE merged", "ece_merged"),
               ("dils", "Δ intent log score vs CVM", "intent_log_score"),
               ("dibr", "Δ intent Brier vs CVM", "intent_brier"),
               ("des", "Δ energy score vs CVM (m)", "energy_score"),
               ("Bils", "Δ intent log score vs base rates", "intent_log_score"),
               ("Bibr", "Δ intent Brier vs base rates", "intent_brier"))}}


def _column(row: dict, code: str) -> str:
    ci = code.endswith("*")
    header, key, nd, stratum = COLUMNS[code.rstrip("*")]
    if code.startswith(("d", "B")):
        p = row.get("paired" if code.startswith("d") else "paired_base_rates") or {}
        p = (p.get("strata") or {}).get(stratum) if stratum else p
        return paired(p[key], nd) if p and p.get(key) else "–"
    src = row.get("strata", {}).get(stratum) if stratum else row
    if src is None:
        return "–"
    if key == "time_s" and _is_num(src.get(key)):
        return num(1e3 * src[key], nd)
    return cell(src, key, nd, ci)


def table(t: Any, codes: str, methods: Any = None) -> str:
    """The rows of Table I file ``t`` (a :class:`TableView`) with the columns ``codes`` (all
    rows but ``Base rates`` unless ``methods`` names the rows)."""
    data = unwrap(t)
    cols = codes.split()
    rows = [r for r in data["rows"] if (r["method"] != "Base rates" if methods is None
                                        else r["method"] in methods)]
    body = [[r["method"]] + [_column(r, c) for c in cols] for r in rows]
    return md_table(["Method"] + [COLUMNS[c.rstrip("*")][0] for c in cols], body)


def caption(t: Any) -> str:
    data, name = unwrap(t), t.path.split("/")[-1]
    how = ("fitted on the source, tested on every target case" if data["folds"] == 1 else
           f"{data['folds']}-fold track-level CV (seed {data['seed']})")
    s = (f"`{data['dataset']}`, `{data['protocol']}` protocol, {how}, {data['n_cases']} "
         f"cases ([`{name}`]({RESULTS_LINK}/{name})")
    if _is_num(data.get("wall_time_s")):
        s += f", wall time {num(data['wall_time_s'], 0)} s"
    return s + ")."


def overview(tabs: Files) -> str:
    """CVM beside the best learned row (the Oracle is a bound) of every main Table I file."""
    body = []
    for k in ("syn", "cq", "cc", "cq2cc", "cc2cq", "tsyn"):
        data = unwrap(tabs[k])
        cvm = next(r for r in data["rows"] if r["method"] == "CVM")
        learned = [r for r in data["rows"]  # the main methods, not the ablation's variants
                   if r["method"] not in ("CVM", "Oracle") and " " not in r["method"]]

        def best(key: str, nd: int, high: bool, learned: list = learned) -> str:
            shown = [(num(r[key], nd), r["method"]) for r in learned]
            top = num((max if high else min)(float(v) for v, _ in shown), nd)
            return f"{top} ({', '.join(m for v, m in shown if v == top)})"

        body.append([LABELS[k], data["protocol"], str(data["n_cases"]),
                     num(cvm["accuracy_pct"], 1), best("accuracy_pct", 1, True),
                     num(cvm["fde_m"], 2), best("fde_m", 2, False), num(cvm["nll"], 2),
                     best("nll", 2, False)])
    return md_table(["data", "protocol", "cases", "CVM acc. (%)", "best learned acc. (%)",
                     "CVM FDE (m)", "best learned FDE (m)", "CVM NLL",
                     "best learned NLL"], body)


#: Figures made before today's defaults, left out until rerun: the calibration run's notes
#: and reliability diagram and the predictions figure show the earlier B-CASNSC-3, the
#: behaviour weights were measured on it.
STALE_FIGURES = ("behaviour_weights.json", "synthetic_calibration.md",
                 "synthetic_predictions.png", "synthetic_reliability.png")


def files_table(inp: dict) -> str:
    """The files grouped by the command that writes them; those left out on one line."""
    groups: dict[str, list[str]] = {}
    results = sorted(set(inp["tables"]) | ({"bench.json"} if inp["bench"] else set()))
    for n in results + inp["figures"]:
        stale = n in STALE_FIGURES or (n in EARLIER and not EARLIER[n])
        key = ("left out (earlier defaults)" if stale else
               f"`{COMMANDS[n]}`" if n in COMMANDS else "(no command recorded)")
        groups.setdefault(key, []).append(f"`{n}`")
    return md_table(["written by", "files"], [[k, ", ".join(v)] for k, v in
                                               sorted(groups.items())])


def sharpness_table(fig: View) -> str:
    rows = need(fig)["rows"]
    strata = sorted({k for r in rows for k in r["strata"]})
    body = [[num(r["gamma"], 2), num(r["accuracy_pct"], 1)]
            + [num(r["strata"][k], 1) for k in strata]
            + [num(r["brier"], 3), num(r["ece"], 3), num(r["nll"], 3)] for r in rows]
    return md_table(["gamma", "accuracy (%)"] + [f"{k} (%)" for k in strata]
                    + ["Brier", "ECE", "NLL"], body)


def route_gap_table(cal: View) -> str:
    body = [[r["method"], num(r["route_gap_mean"], 3), num(r["route_gap_p90"], 3)]
            for r in need(cal)["rows"]]
    return md_table(["Method", "route gap, mean", "route gap, p90"], body)


def calibration_table(tabs: Files, methods: list[str]) -> str:
    body = []
    for k in ("syn", "cq", "cc", "cq2cc", "cc2cq"):
        data = unwrap(tabs[k])
        for r in data["rows"]:
            if r["method"] in methods:
                body.append([LABELS[k], r["method"]] + [cell(r, key, nd, ci=False) for key, nd
                                                        in (("nll", 2), ("brier", 3), ("ece", 3))])
    return md_table(["data", "Method", "NLL", "Brier", "ECE"], body)


# (key, subkey, comparison, target, text of the target); targets are requirements, not results
BENCH_TARGETS = [
    ("fit_s", "casnsc3", "<=", 30.0, "<= 30 s"),
    ("fit_s_scaling_ratio", None, "<=", 16.0, "<= 16 (16x the tracks)"),
    ("peak_rss_mb", None, "<", 2000.0, "< 2000 MB"),
    ("predict_single_ms", None, "<=", 5.0, "<= 5 ms"),
    ("predict_batch_ms_per_ped", "1024", "<=", 0.1, "<= 0.1 ms per pedestrian"),
    ("speedup_vs_gpytorch_loop", None, ">=", 100.0, ">= 100x"),
    ("predict_single_ms_fast", None, "<=", 5.0, "<= 5 ms (with fast variances)"),
    ("predict_batch_ms_per_ped_fast", "1024", "<=", 0.3,
     "<= 0.3 ms per pedestrian with fast variances"),
    ("fast_var_max_path_err_m", None, "<=", 0.01, "<= 0.01 m"),
    ("fast_var_max_weight_err", None, "<=", 1e-3, "<= 1e-3"),
    ("reproduce_quick_s", "speedup", ">=", 1.6, ">= 1.6x with 2 workers"),
]


def bench_targets(bench: View) -> str:
    body = []
    for key, sub, op, target, text in BENCH_TARGETS:
        v = need(bench).get(key)
        v = v.get(sub) if sub is not None and isinstance(v, dict) else v
        if _is_num(v):
            ok = {"<=": v <= target, "<": v < target, ">=": v >= target}[op]
            body.append([f"`{key}`" + (f" at `{sub}`" if sub else ""), f"{v:.4g}", text,
                         "met" if ok else "**not met**"])
    return md_table(["measure", "measured", "target", ""], body)


#: The stages of ``predict``'s timing, in order, with their meaning.
STAGES = (("observed_s", "observation windows, velocities and features"),
          ("source_s", "source likelihoods: every observed sample under every unitary pattern"),
          ("candidates_s", "candidate rows, their prior and their likelihoods"),
          ("rollout_s", "feature program, the rollout steps and the variances along them"),
          ("behaviours_s", "the behaviour candidates (B-CASNSC only)"),
          ("total_s", "the whole call"))


def stages_table(bench: View) -> str:
    single = need(bench).get("predict_single_stages_ms") or {}
    batch = need(bench).get("predict_batch_stages_ms_per_ped") or {}
    body = [[f"`{k}`", num(single[k], 2) if _is_num(single.get(k)) else "–",
             num(batch[k], 2) if _is_num(batch.get(k)) else "–", text]
            for k, text in STAGES if k in single or k in batch]
    return md_table(["stage", "one `predict` (ms)", "largest batch (ms per pedestrian)",
                     "what it does"], body)


def _sub_key(s: str) -> tuple:
    """Sub-keys in numeric order where they start with a number (1, 64, 1024)."""
    m = re.match(r"\d+", s)
    return (0, int(m.group()), s) if m else (1, 0, s)


def posterior_section(md: str | None, heading: str) -> str:
    """The body of one ``## heading`` section of ``figures/transition_posterior.md``."""
    if md is None:
        raise MissingValue("figures/transition_posterior.md (missing)")
    out, inside = [], False
    for line in md.splitlines():
        if line.startswith("## "):
            if inside:
                break
            inside = line[3:].startswith(heading)
        elif inside:
            out.append(line)
    if not any(x.strip() for x in out):
        raise MissingValue(f"figures/transition_posterior.md › {heading}")
    return "\n".join(out).strip("\n")


def figure(inp: dict, name: str, alt: str) -> str:
    if name not in inp["figures"]:
        raise MissingValue(f"figures/{name} (missing)")
    return f"![{alt}]({FIGURES_LINK}/{name})"


# ---------------------------------------------------------------------------------------------
# rendering


def environment() -> jinja2.Environment:
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(TEMPLATES)),
                             undefined=jinja2.StrictUndefined, trim_blocks=True,
                             lstrip_blocks=True, keep_trailing_newline=True, autoescape=False)
    env.filters.update(n=lambda v, nd=1: num(unwrap(v), nd), paired=paired,
                       verdict=verdict, mm=lambda v: num(1e3 * v, 1))
    env.globals.update(table=table, caption=caption, D=DEFINITIONS, CITY=CITY)
    return env


def context(inp: dict) -> dict:
    tabs = {k: TableView(current_rows(name, inp["tables"][name]), f"results/{name}")
            for k, name in FILES.items() if name in inp["tables"]}
    files = Files(tabs, "results")
    notes = {name: View(current_rows(name, d) if name in EARLIER else d, f"figures/{name}")
             for name, d in inp["notes"].items()}

    def note(name: str) -> View:
        return notes.get(name) or Absent(None, f"figures/{name}")

    bench = inp["bench"]
    variants = [k for k in tabs if k.startswith("abl_") or k in ("cq2cc", "cc2cq")]
    left_out = sorted({r["method"] for k in variants for r in inp["tables"][FILES[k]]["rows"]}
                      - {r["method"] for k in variants for r in tabs[k].value["rows"]})
    intent = [k for k in ("cq", "cc") if k in tabs and "intent_mean_proba" in next(
        (r for r in tabs[k].value["rows"] if r["method"] == "B-CASNSC-3"), {})]
    return {"T": files, "left_out": left_out, "note": note, "SCRIPT": SCRIPT, "intent": intent,
            "bench": context_bench(bench),
            "overview": lambda: overview(files), "files_table": lambda: files_table(inp),
            "sharpness_table": lambda: sharpness_table(note("sharpness.json")),
            "route_gap_table": lambda: route_gap_table(note("synthetic_calibration.json")),
            "calibration_table": lambda *m: calibration_table(files, list(m)),
            "bench_targets": lambda: bench_targets(context_bench(bench)),
            "stages_table": lambda: stages_table(context_bench(bench)),
            "posterior": lambda h: posterior_section(inp["posterior_md"], h),
            "figure": lambda name, alt: figure(inp, name, alt)}


def context_bench(bench: dict | None) -> View:
    return View(bench, "results/bench.json") if bench else Absent(None, "results/bench.json")


def _template_line(tb: Any) -> str:
    """``template:line`` of the innermost template frame of a traceback, if any."""
    where = ""
    while tb is not None:
        name = tb.tb_frame.f_code.co_filename
        if name.endswith(".j2"):
            where = f" (needed at {Path(name).name}:{tb.tb_lineno})"
        tb = tb.tb_next
    return where


def render(inputs: dict) -> str:
    """The generated README, or :class:`MissingValue` naming the value a sentence needs."""
    try:
        text = environment().get_template("README.md.j2").render(context(inputs))
    except (MissingValue, jinja2.UndefinedError) as exc:
        raise MissingValue(f"a value the text needs is missing: {exc}"
                           f"{_template_line(exc.__traceback__)}") from None
    head, _, body = re.sub(r"\n{3,}", "\n\n", text).partition("\n")  # the head line stays
    return head + "\n" + reflow(body).rstrip("\n") + "\n"


def wrap(text: str, width: int) -> list[str]:
    words, out = text.split(), [""]
    for w in words:
        if out[-1] and len(out[-1]) + 1 + len(w) > width:
            out.append(w)
        else:
            out[-1] = f"{out[-1]} {w}" if out[-1] else w
    return out


def reflow(text: str, width: int = 96) -> str:
    """Paragraphs and bullets re-wrapped to ``width`` (tables, headings, images, code kept)."""
    blocks = []
    for block in text.split("\n\n"):
        rows = block.split("\n")
        if not block.strip() or any(r.startswith(("|", "#", "!", "```")) for r in rows):
            blocks.append(block)
            continue
        items: list[str] = []
        for r in rows:
            if r.startswith("- ") or not items:
                items.append(r.strip() if not r.startswith("- ") else r)
            else:
                items[-1] += " " + r.strip()
        out = []
        for it in items:
            if it.startswith("- "):
                w = wrap(it[2:], width - 2)
                out += ["- " + w[0]] + ["  " + x for x in w[1:]]
            else:
                out += wrap(it, width)
        blocks.append("\n".join(out))
    return "\n\n".join(blocks)


def headline_table(results: Path = DEFAULT_RESULTS) -> str:
    """The top-level README's headline table (synthetic Table I, main rows), from the JSON."""
    data = check_table(results / "synthetic_table1.json",
                       _read_json(results / "synthetic_table1.json"))
    cols = [("accuracy_pct", "Accuracy (%)", 1), ("fde_m", "FDE (m)", 2), ("nll", "NLL", 2),
            ("ece", "ECE", 3)]
    rows = [r for r in data["rows"]
            if r["method"] in ("CVM", "Oracle", "ASNSC", "CASNSC-3", "B-CASNSC-3")]
    body = [[r["method"]] + [cell(r, k, nd) for k, _, nd in cols] for r in rows]
    return md_table(["Method"] + [h for _, h, _ in cols], body) + "\n"


# ---------------------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", type=Path, default=DEFAULT_RESULTS,
                    help="folder of the result JSONs (default: experiments/results)")
    ap.add_argument("--figures", type=Path, default=DEFAULT_FIGURES,
                    help="folder of the figures and notes (default: experiments/figures)")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT,
                    help="file to write or check (default: experiments/README.md)")
    ap.add_argument("--check", action="store_true",
                    help="write nothing; exit 1 if --out differs from what would be written")
    args = ap.parse_args(argv)
    try:
        text = render(load_inputs(args.results, args.figures))
    except ResultsError as exc:
        print(f"make_readme.py: error: {exc}", file=sys.stderr)
        return 2
    if args.check:
        current = args.out.read_text(encoding="utf-8") if args.out.is_file() else ""
        if current != text:
            diff = difflib.unified_diff(current.splitlines(), text.splitlines(),
                                        str(args.out), "regenerated", lineterm="", n=1)
            print(f"make_readme.py: {args.out} is out of date with the result files; run "
                  f"`python {SCRIPT}` to regenerate it.", file=sys.stderr)
            lines = list(diff)
            print("\n".join(lines[:40] + ["..."] * (len(lines) > 40)), file=sys.stderr)
            return 1
        return 0
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(text)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
