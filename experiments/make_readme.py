"""Generate ``experiments/README.md`` from the result files.

Every measured number in the generated file is read from ``experiments/results/*.json`` (the
Table I files written by ``bayes-casnsc reproduce`` and the experiment scripts, and
``bench.json`` of ``bayes-casnsc bench``) or from the generated notes in
``experiments/figures/`` (``synthetic_calibration.json``, ``transition_posterior.md``). The
explanations between the tables are static text kept in this script; where they quote a
number it is filled in from the JSONs. Inputs are read in sorted order and numbers are
formatted with fixed precision, so the output is a pure function of the inputs.

    python experiments/make_readme.py            # write experiments/README.md
    python experiments/make_readme.py --check    # exit 1 if the file differs from the output
    python experiments/make_readme.py --results DIR --figures DIR --out FILE

Only the standard library is used (no import of ``bayes_casnsc``), so the file can be
regenerated without the package's dependencies.
"""

from __future__ import annotations

import argparse
import difflib
import json
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
DEFAULT_RESULTS = HERE / "results"
DEFAULT_FIGURES = HERE / "figures"
DEFAULT_OUT = HERE / "README.md"
SCRIPT = "experiments/make_readme.py"

# Links in the generated file are relative to experiments/README.md.
RESULTS_LINK = "results"
FIGURES_LINK = "figures"

CITY = {"6_22_NR_1": "Chongqing", "changchun_pudong_507_009": "Changchun"}
RECORDINGS = ("6_22_NR_1", "changchun_pudong_507_009")
SIND_PATH = {"6_22_NR_1": "Chongqing/6_22_NR_1",
             "changchun_pudong_507_009": "Changchun/changchun_pudong_507_009"}
PROTOCOLS = ("decision", "sliding")

# (key, header, decimals) of a Table I row; every row must carry the first eight.
METRICS = [("accuracy_pct", "Accuracy (%)", 1), ("mhd_m", "MHD (m)", 2),
           ("auc_m2", "AUC (m²)", 1), ("ade_m", "ADE (m)", 2), ("fde_m", "FDE (m)", 2),
           ("nll", "NLL", 2), ("brier", "Brier", 3), ("ece", "ECE", 3)]
TIME = ("time_s", "Time (s)", 4)
REQUIRED_TOP = {"dataset": str, "protocol": str, "n_cases": int, "folds": int, "seed": int,
                "rows": list}
BENCH_REQUIRED = ("predict_single_ms", "predict_batch_ms_per_ped", "fit_s", "device",
                  "threads", "dtype")


class ResultsError(Exception):
    """A result file is missing, unreadable or not in the expected shape."""


class Missing(Exception):
    """A value a note needs is absent; the note is left out."""


# ---------------------------------------------------------------------------------------------
# loading and validation


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _read_json(path: Path) -> Any:
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ResultsError(f"{path}: cannot read: {exc}") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise ResultsError(f"{path}: not valid JSON: {exc}") from None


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
        if isinstance(val, dict):
            for sub, v in val.items():
                leaves(v, f"{where}.{sub}")
        elif isinstance(val, list):
            for i, v in enumerate(val):
                leaves(v, f"{where}[{i}]")
        elif not (_is_num(val) or isinstance(val, (str, bool)) or val is None):
            raise ResultsError(f"{path}: {where} is not a number, string or object")

    for key, val in data.items():
        leaves(val, key)
    return data


def check_calibration(path: Path, data: Any) -> dict:
    if not isinstance(data, dict) or not isinstance(data.get("rows"), list) or not data["rows"]:
        raise ResultsError(f"{path}: expected an object with a non-empty 'rows' list")
    for i, row in enumerate(data["rows"]):
        if not isinstance(row, dict) or not isinstance(row.get("method"), str):
            raise ResultsError(f"{path}: rows[{i}] has no string 'method'")
        for key in ("accuracy_pct", "nll", "brier", "ece"):
            if not _is_num(row.get(key)):
                raise ResultsError(f"{path}: rows[{i}] ({row['method']}) has no number {key!r}")
    return data


def load_inputs(results: Path, figures: Path) -> dict:
    """Every input, validated: ``{"tables": {name: data}, "bench": ..., "calibration": ...}``."""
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
    calibration = None
    cal_path = figures / "synthetic_calibration.json"
    if cal_path.is_file():
        calibration = check_calibration(cal_path, _read_json(cal_path))
    posterior_md = None
    post_path = figures / "transition_posterior.md"
    if post_path.is_file():
        posterior_md = post_path.read_text(encoding="utf-8")
    compile_fig = None
    comp_path = figures / "compile_rollout.json"
    if comp_path.is_file():
        compile_fig = check_bench(comp_path, _read_json(comp_path), ("H", "eager", "torch"))
    weights = None
    w_path = figures / "behaviour_weights.json"
    if w_path.is_file():
        weights = check_bench(w_path, _read_json(w_path), ("datasets", "method"))
    turning = None
    turn_path = figures / "turning_hypotheses.json"
    if turn_path.is_file():
        turning = check_bench(turn_path, _read_json(turn_path), ("datasets", "hypotheses"))
    sharp = None
    sharp_path = figures / "sharpness.json"
    if sharp_path.is_file():
        sharp = check_bench(sharp_path, _read_json(sharp_path), ("rows", "method"))
    figure_files = sorted(p.name for p in figures.iterdir() if p.is_file()) \
        if figures.is_dir() else []
    return {"tables": tables, "bench": bench, "calibration": calibration,
            "posterior_md": posterior_md, "figures": figure_files, "compile": compile_fig,
            "turning": turning, "behaviour_weights": weights, "sharpness": sharp}


# ---------------------------------------------------------------------------------------------
# formatting


def num(v: float, nd: int) -> str:
    s = f"{v:.{nd}f}"
    if s.startswith("-") and float(s) == 0.0:
        s = s[1:]
    return s


def cell(row: dict, key: str, nd: int, ci: bool = True) -> str:
    v = row.get(key)
    if not _is_num(v):
        return "–"
    s = num(v, nd)
    pair = row.get("ci95", {}).get(key) if ci else None
    if pair:
        s += f" [{num(pair[0], nd)}, {num(pair[1], nd)}]"
    return s


def md_table(header: list[str], rows: list[list[str]], align: str | None = None) -> list[str]:
    sep = align or "|" + "|".join("---" for _ in header) + "|"
    return (["| " + " | ".join(header) + " |", sep]
            + ["| " + " | ".join(r) + " |" for r in rows])


def result_table(rows: list[dict], cols: list[tuple[str, str, int]],
                 methods: list[str] | None = None) -> list[str]:
    header = ["Method", "n"] + [h for _, h, _ in cols]
    body = []
    for r in rows:
        if methods is not None and r["method"] not in methods:
            continue
        body.append([r["method"], str(r["n_cases"])] + [cell(r, k, nd) for k, _, nd in cols])
    return md_table(header, body)


def caption(data: dict, source: str) -> str:
    if data["folds"] == 1:
        how = "fitted on the source, tested on every target case"
    else:
        how = f"{data['folds']}-fold track-level CV (seed {data['seed']})"
    s = (f"Dataset `{data['dataset']}`, protocol `{data['protocol']}`, {how}, "
         f"{data['n_cases']} cases; mean [95% bootstrap CI]. Source: "
         f"[`{source}`]({RESULTS_LINK}/{source})")
    if isinstance(data.get("wall_time_s"), (int, float)):
        s += f"; wall time {num(data['wall_time_s'], 0)} s"
    s += "."
    if data.get("skipped"):
        s += " Skipped: " + "; ".join(str(x) for x in data["skipped"]) + "."
    return s


def fit_times(data: dict) -> str:
    parts = [f"{r['method']} {num(r['fit_time_s'], 1)} s" for r in data["rows"]
             if _is_num(r.get("fit_time_s")) and r["method"] != "CVM"]
    what = "Fit time" if data["folds"] == 1 else "Mean fit time per fold"
    return (f"{what}: " + ", ".join(parts) + ".") if parts else ""


def learned_below_cvm(data: dict | None) -> bool:
    """Whether every learned row is below CVM on accuracy, FDE and NLL (all cases)."""
    cvm = row_of(data, "CVM")
    learned = [r for r in data["rows"] if r["method"] != "CVM"]
    if not learned:
        raise Missing("learned rows")
    return all(r["accuracy_pct"] < cvm["accuracy_pct"] and r["fde_m"] > cvm["fde_m"]
               and r["nll"] > cvm["nll"] for r in learned)


def full_tables(data: dict, source: str, cols: list[tuple[str, str, int]],
                level: str = "") -> list[str]:
    out = [caption(data, source), "", f"{level}**all cases**", ""]
    out += result_table(data["rows"], cols)
    strata = sorted({s for r in data["rows"] for s in r.get("strata", {})})
    for s in strata:
        rows = [r["strata"][s] for r in data["rows"] if s in r.get("strata", {})]
        out += ["", f"{level}**stratum: {s}**", ""] + result_table(rows, cols)
    ft = fit_times(data)
    if ft:
        out += ["", ft]
    return out


# ---------------------------------------------------------------------------------------------
# value lookup for the notes


def row_of(data: dict | None, method: str, stratum: str | None = None) -> dict:
    if data is None:
        raise Missing(method)
    for r in data["rows"]:
        if r["method"] == method:
            if stratum is None:
                return r
            if stratum in r.get("strata", {}):
                return r["strata"][stratum]
    raise Missing(f"{method}/{stratum}")


def val(data: dict | None, method: str, key: str, stratum: str | None = None) -> float:
    v = row_of(data, method, stratum).get(key)
    if not _is_num(v):
        raise Missing(key)
    return v


def note(fn: Callable[[], list[str]]) -> list[str]:
    """A note's lines, or nothing when a value it quotes is missing."""
    try:
        return fn()
    except Missing:
        return []


def wrap(text: str, width: int = 96) -> list[str]:
    """Re-flow one paragraph (static prose kept on short lines in the output)."""
    words = text.split()
    lines, cur = [], ""
    for w in words:
        if cur and len(cur) + 1 + len(w) > width:
            lines.append(cur)
            cur = w
        else:
            cur = f"{cur} {w}" if cur else w
    if cur:
        lines.append(cur)
    return lines


def para(text: str) -> list[str]:
    return wrap(text) + [""]


def bullet(text: str) -> list[str]:
    lines = wrap(text, 94)
    return ["- " + lines[0]] + ["  " + x for x in lines[1:]]


def sind_name(rec: str, protocol: str) -> str:
    return f"sind_{rec}_{protocol}.json"


def transfer_name(src: str, dst: str) -> str:
    return f"transfer_{src}_to_{dst}_sliding.json"


def figure(inp: dict, name: str, alt: str, text: str) -> list[str]:
    if name not in inp["figures"]:
        return []
    return [f"![{alt}]({FIGURES_LINK}/{name})", "", f"*{text}*", ""]


# ---------------------------------------------------------------------------------------------
# static descriptions of the files


COMMANDS = {
    "synthetic_table1.json": (
        "Table I on the synthetic intersection (decision protocol, every method)",
        "bayes-casnsc reproduce --data synthetic --protocol decision --jobs 2 --out out  "
        "# out/table1.json"),
    "synthetic_calibration_table1.json": (
        "the calibration run's Table I (CVM, ASNSC, CASNSC-3, B-CASNSC-3, same folds)",
        "python experiments/calibration.py out/cal  # out/cal/table1.json"),
    "synthetic_bcasnsc3_marginal_source_table1.json": (
        "B-CASNSC-3 with `marginalize_source=True` on the same folds",
        "see [the source-marginalisation section](#keeping-the-uncertainty-over-the-source-atom)"),
    "bench.json": (
        "the speed benchmark (fixed seeded synthetic inputs)",
        "bayes-casnsc bench --threads 2 --json bench.json"),
}
for _rec in RECORDINGS:
    for _prot in PROTOCOLS:
        COMMANDS[sind_name(_rec, _prot)] = (
            f"Table I on SinD {CITY[_rec]} `{_rec}`, {_prot} protocol",
            f"bayes-casnsc reproduce --data sind:../shared/data/sind/{SIND_PATH[_rec]} "
            f"--protocol {_prot} --out out_{_rec}_{_prot}  # table1.json")
for _a, _b in ((0, 1), (1, 0)):
    COMMANDS[transfer_name(RECORDINGS[_a], RECORDINGS[_b])] = (
        f"fitted on {CITY[RECORDINGS[_a]]}, tested on every {CITY[RECORDINGS[_b]]} window",
        "python experiments/transfer_sind.py out/transfer_sind")

for _rec in RECORDINGS:
    COMMANDS[f"prior_mean_{_rec}_sliding.json"] = (
        f"(B-)CASNSC-3 with and without the constant-velocity prior mean on SinD "
        f"{CITY[_rec]}, sliding protocol, beside CVM",
        "python experiments/prior_mean_sind.py out/prior_mean_sind")

for _a, _b in ((0, 1), (1, 0)):
    COMMANDS[f"pooled_{RECORDINGS[_a]}_sliding.json"] = (
        f"SinD {CITY[RECORDINGS[_a]]}, 5-fold track CV (sliding), every training fold pooled "
        f"with all of {CITY[RECORDINGS[_b]]}",
        "python experiments/pooled_sind.py out/pooled_sind")

ABLATION_FILES = [f"ablation_{rec}_sliding.json" for rec in RECORDINGS] + [
    "ablation_synthetic_decision.json"]
for _name in ABLATION_FILES:
    _where = ("the synthetic intersection, decision protocol" if "synthetic" in _name else
              f"SinD {CITY[_name[9:-13]]}, sliding protocol")
    COMMANDS[_name] = (f"the ablation of the project's model on {_where}",
                       "python experiments/ablation.py out/ablation")

COMMANDS["transfer_synthetic.json"] = (
    "fitted on the default synthetic geometry, tested on the second one (decision protocol)",
    "python experiments/transfer_synthetic.py out/transfer  # out/transfer/transfer.json")

COMMANDS["oracle_synthetic_decision.json"] = (
    "the route oracle (true route probabilities over the routes) beside CVM, synthetic "
    "intersection, decision protocol, Table I folds",
    "python experiments/oracle_synthetic.py out/oracle")

FIGURE_COMMANDS = {
    "synthetic_atoms.png": "`atoms.png` of `bayes-casnsc reproduce --out out` (first fold's ASNSC "
                           "dictionary)",
    "synthetic_predictions.png": "`predictions.png` of `bayes-casnsc reproduce --out out`",
    "synthetic_calibration.json": "`calibration.json` of `python experiments/calibration.py "
                                  "out/cal`",
    "synthetic_calibration.md": "`calibration.md` of `python experiments/calibration.py out/cal`",
    "synthetic_reliability.png": "`reliability.png` of `python experiments/calibration.py "
                                 "out/cal`",
    "transition_posterior.md": "`python experiments/transition_posterior.py`",
    "transition_context_effect.png": "`python experiments/transition_posterior.py`",
    "transition_inference.md": "`python experiments/transition_posterior.py --measure`",
    "behaviour_weights.json": "`behaviour_weights.json` of `python "
                              "experiments/behaviour_weights.py out/bw`",
    "turning_hypotheses.json": "`turning_hypotheses.json` of `python "
                               "experiments/turning_hypotheses.py out/turning`",
    "compile_rollout.json": "`compile_rollout.json` of `python experiments/compile_rollout.py "
                            "out/compile`",
    "sharpness.json": "`sharpness.json` of `python experiments/sharpness.py out/sharpness`",
}
for _rec in RECORDINGS:
    FIGURE_COMMANDS[f"sind_{_rec}_map.png"] = "`python experiments/sind_maps.py`"


# ---------------------------------------------------------------------------------------------
# sections


def sec_intro() -> list[str]:
    out = [f"*Generated by `{SCRIPT}` from `experiments/results/*.json` and "
           "`experiments/figures/`; do not edit by hand.*", "", "# Experiments", ""]
    out += para(
        "Measured results of `bayes_casnsc`: the paper's Table I on the built-in synthetic "
        "intersection and on two SinD recordings, the calibration of the candidate weights, "
        "the Bayesian transition model, transfer between intersections and the speed "
        "benchmark. `results/` holds the result JSONs, `figures/` the figures and generated "
        "notes. This file is generated from them by `python experiments/make_readme.py` "
        "(`--check` tells whether it is up to date); the explanations are lab notes kept in "
        "that script, and every number they quote is read from the JSONs.")
    out += para(
        "The SinD recordings are not part of the repository: the commands below read them from "
        "`../shared/data/sind` (or `$BAYES_CASNSC_SIND`). All measurements were taken on CPU "
        "(2 cores); times depend on the machine and on what else ran beside them.")
    return out


def sec_files(inp: dict) -> list[str]:
    out = ["## The result files and the commands that produce them", ""]
    out += para(
        "Each Table I file is the `table1.json` that the command writes, copied into "
        "`results/` under the name shown (keys `dataset`, `protocol`, `n_cases`, `folds`, "
        "`seed`, `rows`; each row has the metric means, `ci95` and, for the sliding protocol "
        "and whenever a data set has more than one stratum, `strata`).")
    body = []
    names = sorted(inp["tables"]) + (["bench.json"] if inp["bench"] is not None else [])
    for name in sorted(names):
        what, cmd = COMMANDS.get(name, ("(not described)", "(no command recorded)"))
        cmd_s = cmd if cmd.startswith("see ") else f"`{cmd}`"
        body.append([f"[`{name}`]({RESULTS_LINK}/{name})", what, cmd_s])
    out += md_table(["file", "what", "command"], body) + [""]
    figs = [f for f in inp["figures"] if f in FIGURE_COMMANDS]
    if figs:
        out += ["Figures and notes in `figures/`:", ""]
        out += md_table(["file", "written by"],
                        [[f"[`{f}`]({FIGURES_LINK}/{f})", FIGURE_COMMANDS[f]] for f in figs])
        out += [""]
    others = [f for f in inp["figures"] if f not in FIGURE_COMMANDS]
    if others:
        out += ["Other files in `figures/`: " + ", ".join(
            f"[`{f}`]({FIGURES_LINK}/{f})" for f in others) + ".", ""]
    earlier = [f for f in EARLIER_DEFAULTS if f in names or f in inp["figures"]]
    if earlier:
        out += para(
            "Written before the estimator default of 2026-12-17 (the behaviour categorical's "
            "context chosen on its labelled windows, `behaviour_context=\"auto\"`) and not "
            "rerun since, so their B-CASNSC-3 rows have the corner's signals and curbs always "
            "read by the behaviour categorical (and the paper's mean speed without a speed "
            "spread, the default until the second change of that day): "
            + ", ".join(f"`{f}`" for f in earlier) + ". The ablation files mark each row "
            "with the defaults it was measured with (`defaults`). In the two SinD transfer "
            "files the `B-CASNSC-3 ...` variants were measured with that second default, which "
            f"their row `{BASE}` holds fixed; `B-CASNSC-3` there has the current defaults.")
    out += para(
        "Every command above also has a fast smoke configuration: the experiment scripts run a "
        "tiny version with `CI` set in the environment, and `reproduce`/`bench` take `--quick`.")
    return out


#: Result files and figures whose B-CASNSC-3 (and ASNSC-CV) rows were measured with the
#: defaults before 2026-12-17 (lab note: kept until they are rerun).
EARLIER_DEFAULTS = (
    "synthetic_calibration_table1.json",
    "synthetic_bcasnsc3_marginal_source_table1.json", "transfer_synthetic.json",
    "prior_mean_6_22_NR_1_sliding.json", "prior_mean_changchun_pudong_507_009_sliding.json",
    "behaviour_weights.json", "synthetic_calibration.json", "synthetic_calibration.md")


def sec_overview(inp: dict) -> list[str]:
    out = ["## Learned models against constant velocity", ""]
    out += para(
        "For every Table I file (all cases): constant velocity (CVM) beside the best learned row "
        "on accuracy (higher is better), FDE and NLL (lower is better); the synthetic `Oracle` "
        "row is a bound, not a learned row. Computed from the JSONs.")
    body = []
    order = (["synthetic_table1.json"]
             + [sind_name(r, p) for r in RECORDINGS for p in PROTOCOLS]
             + [transfer_name(RECORDINGS[a], RECORDINGS[b]) for a, b in ((0, 1), (1, 0))])
    for name in order:
        data = inp["tables"].get(name)
        if data is None:
            continue
        try:
            cvm = row_of(data, "CVM")
        except Missing:
            continue
        # the Oracle reads the simulator's truth: a bound, not a learned row
        learned = [r for r in data["rows"] if r["method"] not in ("CVM", "Oracle")]
        if not learned:
            continue
        def best(key: str, nd: int, high: bool, learned: list = learned) -> str:
            shown = [(num(r[key], nd), r["method"]) for r in learned]
            top = (max if high else min)(float(v) for v, _ in shown)
            value = num(top, nd)
            return f"{value} ({', '.join(m for v, m in shown if v == value)})"

        body.append([
            f"[`{data['dataset']}`]({RESULTS_LINK}/{name})", data["protocol"],
            str(data["n_cases"]),
            num(cvm["accuracy_pct"], 1), best("accuracy_pct", 1, True),
            num(cvm["fde_m"], 2), best("fde_m", 2, False),
            num(cvm["nll"], 2), best("nll", 2, False)])
    out += md_table(["data", "protocol", "cases", "CVM acc. (%)", "best learned acc. (%)",
                     "CVM FDE (m)", "best learned FDE (m)", "CVM NLL", "best learned NLL"], body)
    out += [""]

    def synthetic() -> list[str]:
        data = inp["tables"].get("synthetic_table1.json")
        cvm, b = row_of(data, "CVM"), row_of(data, "B-CASNSC-3")
        if not (b["accuracy_pct"] > cvm["accuracy_pct"] and b["fde_m"] < cvm["fde_m"]
                and b["nll"] < cvm["nll"]):
            return []
        return para("On the synthetic intersection B-CASNSC-3 is ahead of constant velocity on "
                    "accuracy, FDE and NLL.")

    def reading() -> list[str]:
        sliding = [inp["tables"].get(sind_name(r, "sliding")) for r in RECORDINGS]
        if not all(learned_below_cvm(d) for d in sliding):
            b = [row_of(d, "B-CASNSC-3") for d in sliding]
            c = [row_of(d, "CVM") for d in sliding]
            if not all(x["nll"] < y["nll"] and x["accuracy_pct"] >= y["accuracy_pct"] - 0.5
                       for x, y in zip(b, c)):
                return []
            return para(
                "On the two SinD recordings (sliding protocol) the project's model B-CASNSC-3 "
                "reaches constant velocity's accuracy ("
                + " and ".join(f"{num(x['accuracy_pct'], 1)}% against "
                               f"{num(y['accuracy_pct'], 1)}%" for x, y in zip(b, c))
                + ") with a lower mixture NLL; that it is better on turning windows is not "
                "established (see [the SinD readings](#reading-the-sind-results)). The paper's "
                "rows stay below constant velocity there.")
        decision = [inp["tables"].get(sind_name(r, "decision")) for r in RECORDINGS]
        dec = " and ".join(str(d["n_cases"]) for d in decision if d is not None)
        return para(
            "On the two SinD recordings **every learned model is below constant velocity** on "
            "the sliding protocol, on accuracy, FDE and NLL alike ("
            + " and ".join(str(d["n_cases"]) for d in sliding)
            + " windows, almost all of them straight walking); the decision protocol finds only "
            f"{dec} cases there, too few to separate the methods. This is a negative result and "
            "is reported as such; see [the SinD readings](#reading-the-sind-results).")

    out += note(synthetic) + note(reading)
    return out


def sec_metrics() -> list[str]:
    out = ["## Metrics", ""]
    out += para(
        "Definitions (`bayes_casnsc/evaluation/metrics.py`). A prediction is a set of candidate "
        "5 s futures with weights and a positional standard deviation per step. *Accuracy*: "
        "the weighted percentage of candidates whose final displacement from the last observed "
        "position is within 40 degrees of the true one. *MHD*: weighted mean modified "
        "Hausdorff distance of the candidates to the true future. *AUC*: the area of the union "
        "of the candidates with weight at least 1% of the total, each buffered by its 2-sigma "
        "positional radius (the paper gives no formula). *ADE/FDE*: average and final "
        "displacement of the most likely candidate. *NLL*: `-(1/H) log sum_j w_j prod_h N(f_h; m_jh, "
        "max(s_jh, 0.1 m)^2 I)`, nats per step of the future. The *correct candidate* is the "
        "lowest-MHD candidate whose end point is within 40 degrees of the true one (none if no "
        "candidate passes); *Brier* is `sum_j (w_j - 1[j correct])^2` (a single-candidate method "
        "gets `1 - hit`); *ECE* is taken over all (case, candidate) pairs in 10 equal-width bins "
        "(Guo et al. 2017). CVM's std grows as `0.05 + 0.3 t` m. Intervals are 95% bootstrap "
        "intervals over the cases. *Time* is per prediction (`predict`, one case at a time).")
    out += para(
        "Protocols: `decision` takes one case per track, when the observation ends as the "
        "pedestrian first enters a corner zone (2.5 s observed, 5 s ahead); `sliding` takes a "
        "window at regular steps wherever the pedestrian is moving. Strata come from the ground "
        "truth only (`evaluation/protocols.py: case_stratum`): `stopping` when the true "
        "future's mean speed is below 0.3 m/s, otherwise `turning` when the true future chord "
        "is more than 30 degrees from the observed chord (the whole observation's "
        "displacement), else `straight`. Files written before this rule (the prior-mean files, "
        "the calibration run's table and the synthetic transfer) carry the earlier strata: `turning` when the future turned by 30 degrees or more from the last "
        "0.5 s heading, CVM's own estimate, which put CVM at 100% on `straight` by "
        "construction. Tables written since also give every method's paired difference "
        "against CVM on the same cases, with a 95% bootstrap interval that resamples tracks "
        "(`evaluation/metrics.py: paired_difference`). Cross-validation is K-fold by track (a "
        "track is never in both train and test).")
    return out


def sec_synthetic(inp: dict) -> list[str]:
    name = "synthetic_table1.json"
    data = inp["tables"].get(name)
    out = ["## Table I on the synthetic intersection", ""]
    if data is None:
        return out + para(f"`results/{name}` is missing; run `{COMMANDS[name][1]}`.")
    out += para(
        "The built-in simulator: a signalized four-way intersection with curbs, crosswalks, "
        "corner zones and pedestrian lights; each simulated pedestrian chooses routes with "
        "known probabilities given the signals. 218 training and 55 test tracks are pooled and "
        "split by track.")
    out += full_tables(data, name, METRICS + [TIME]) + [""]

    def reading() -> list[str]:
        g = lambda m, k, s=None: val(data, m, k, s)  # noqa: E731
        return para(
            "Reading it: on the *decision* cases constant velocity is right whenever the "
            f"pedestrian keeps going straight ({num(g('CVM', 'accuracy_pct', 'straight'), 0)}%) "
            f"and almost never when they turn ({num(g('CVM', 'accuracy_pct', 'turning'), 0)}%). "
            "With the paper's weighting (transition counts times the GP likelihood of the "
            "observed 2.5 s), CASNSC-3 gets "
            f"{num(g('CASNSC-3', 'accuracy_pct', 'turning'), 0)}% of the turning cases (ASNSC "
            f"{num(g('ASNSC', 'accuracy_pct', 'turning'), 0)}%) but pays on straight cases "
            f"({num(g('CASNSC-3', 'accuracy_pct', 'straight'), 0)}%) and only matches CVM "
            f"overall ({num(g('CASNSC-3', 'accuracy_pct'), 1)}% against "
            f"{num(g('CVM', 'accuracy_pct'), 1)}%). Its weights are very sharp (often one "
            "candidate takes all the weight) and badly calibrated (Brier "
            f"{num(g('CASNSC-3', 'brier'), 2)}, ECE {num(g('CASNSC-3', 'ece'), 2)}). "
            "**B-CASNSC-3** (the Bayesian transition model, with the GP likelihood tempered and "
            "the positional spread scaled on an inner split of the training folds) is the best "
            f"learned row on accuracy ({num(g('B-CASNSC-3', 'accuracy_pct'), 1)}%: "
            f"{num(g('B-CASNSC-3', 'accuracy_pct', 'turning'), 1)}% of the turning and "
            f"{num(g('B-CASNSC-3', 'accuracy_pct', 'straight'), 1)}% of the straight cases), "
            "MHD, ADE and FDE, with calibrated weights (ECE "
            f"{num(g('B-CASNSC-3', 'ece'), 3)}) and the lowest NLL; it gives up the tight AUC "
            "(its std is scaled up by the NLL fit, so the 2-sigma union is large): the price of "
            "honest uncertainty.")

    def earlier_defaults() -> list[str]:
        """When the ablation's B-CASNSC-3 row (same folds) differs from this table's: the
        table predates the ablation's defaults."""
        t = inp["tables"].get("ablation_synthetic_decision.json")
        b = row_of(t, "B-CASNSC-3")
        if not b.get("defaults") or all(b[k] == val(data, "B-CASNSC-3", k)
                                        for k in ("accuracy_pct", "fde_m", "nll", "ece")):
            return []
        return para(
            "This table was written before the defaults of the ablation's B-CASNSC-3 row "
            f"(`{b['defaults']}`); B-CASNSC-3 with the current defaults, on the "
            "same folds, is in [the ablation](#synthetic-intersection-decision-protocol): "
            f"{num(b['accuracy_pct'], 1)}% (turning "
            f"{num(val(t, 'B-CASNSC-3', 'accuracy_pct', 'turning'), 1)}%), FDE "
            f"{num(b['fde_m'], 2)} m, NLL {num(b['nll'], 2)}, ECE {num(b['ece'], 3)}.")

    out += note(reading) + note(earlier_defaults)
    out += figure(inp, "synthetic_predictions.png", "Predictions on three synthetic test cases",
                  "Three test cases (rows) for each method (columns): curbs green, training "
                  "tracks grey, observed path pink, true future dashed blue, predicted "
                  "candidates red with their weights.")
    out += figure(inp, "synthetic_atoms.png", "ASNSC dictionary atoms",
                  "The ASNSC dictionary atoms of the first fold on the intersection's grid.")
    out += ["### How the dictionary was chosen", ""]
    out += para(
        "Seeding the atoms from whole trajectories makes the L1 term favour one atom per "
        "route, which leaves no transitions to learn; the atoms are therefore seeded "
        "(k-means++) from track *pieces*. `K = 24` atoms and `lambda = 0.1` are the values at "
        "which the segmentation best recovers the simulator's 24 route segments on the "
        "training tracks only (`python experiments/dictionary_scan.py`, checked by "
        "`tests/test_segmentation.py`). That scan writes no JSON; a past run printed:")
    out += ["> Past measurement (`python experiments/dictionary_scan.py`, training tracks only):",
            "> purity 0.80 at K = 24, lambda = 0.1 (3.2 runs per track); 0.58 at lambda = 1;",
            "> 0.37 at lambda = 3; 0.81 at K = 32, lambda = 0.1 with more runs per track.", ""]
    return out


def sec_calibration(inp: dict) -> list[str]:
    out = ["## Calibration and the true route probabilities", ""]
    cal = inp["calibration"]
    out += para(
        "`python experiments/calibration.py out/cal` fits CVM, ASNSC, CASNSC-3 and B-CASNSC-3 on "
        "the same folds as Table I and scores the decision cases. The simulator knows each "
        "pedestrian's true probabilities of the three first-decision routes given the signals "
        "(`track.info[\"choice_probs\"]`); the predicted probability of a route is the summed "
        "weight of the candidates that `classify_first_route` assigns to it, and the *route "
        "gap* is `|p_pred - p_true|` over the three routes of every case (mean and 90th "
        "percentile).")
    if cal is None:
        return out + para("`figures/synthetic_calibration.json` is missing; run the command "
                          "above and copy its `calibration.json` there.")
    out += [f"Dataset `{cal.get('dataset', '?')}`, protocol `{cal.get('protocol', '?')}`, "
            f"{cal.get('n_cases', '?')} cases. Source: "
            f"[`synthetic_calibration.json`]({FIGURES_LINK}/synthetic_calibration.json) "
            f"(its full Table I: [`synthetic_calibration_table1.json`]"
            f"({RESULTS_LINK}/synthetic_calibration_table1.json)).", ""]
    body = []
    for r in cal["rows"]:
        gap_ci = r.get("route_gap_ci95")
        gap = "–"
        if _is_num(r.get("route_gap_mean")):
            gap = num(r["route_gap_mean"], 3)
            if isinstance(gap_ci, list) and len(gap_ci) == 2:
                gap += f" [{num(gap_ci[0], 3)}, {num(gap_ci[1], 3)}]"
        p90 = num(r["route_gap_p90"], 3) if _is_num(r.get("route_gap_p90")) else "–"
        body.append([r["method"], cell(r, "accuracy_pct", 1), cell(r, "nll", 2),
                     cell(r, "brier", 3), cell(r, "ece", 3), gap, p90])
    out += md_table(["Method", "Accuracy (%)", "NLL (nats/step)", "Brier", "ECE",
                     "route gap, mean", "route gap, p90"], body) + [""]
    betas = cal.get("beta_per_fold")
    if isinstance(betas, list) and betas and all(_is_num(b) for b in betas):
        out += para(
            "B-CASNSC-3's likelihood temperature `beta` chosen per fold: "
            + ", ".join(num(b, 2) for b in betas)
            + " (the GP likelihood of the observed track is trusted at a small fraction of its "
              "face value).")
    out += figure(inp, "synthetic_reliability.png", "Reliability diagram",
                  "Reliability of the candidate weights (each candidate's weight against "
                  "whether it is the correct one); marker area ~ number of candidates in the "
                  "bin.")
    return out


def _posterior_section(md: str, heading: str) -> list[str]:
    """The lines of one ``## heading`` section of a generated note, without the heading."""
    lines = md.splitlines()
    out, inside = [], False
    for line in lines:
        if line.startswith("## "):
            if inside:
                break
            inside = line[3:].startswith(heading)
            continue
        if inside:
            out.append(line)
    while out and not out[0].strip():
        out.pop(0)
    while out and not out[-1].strip():
        out.pop()
    return out


def sec_transition(inp: dict) -> list[str]:
    out = ["## The Bayesian transition model (B-CASNSC)", ""]
    out += para(
        "`bayes_casnsc/transitions/bayes.py`. For a source atom `k` with candidates `S_k` (the "
        "predictor's candidate set, \"stay\" included), a categorical with logits `b_kj + w_kj . "
        "phi(c)`: `phi` is the green level of the nearest corner's two crosswalks at the "
        "transition (-1 red, 0 yellow/unknown, +1 green; curb distances optional), `b_kj ~ "
        "N(log(n_kj + 0.5), 1)` is centred on the log smoothed transition counts (so `w = 0` is "
        "the count model) and `w_kj ~ N(0, tau_f)` with one pooled `tau_f ~ HalfNormal(1)` per "
        "feature shared by all pairs (most pairs see a handful of transitions: a per-pair scale "
        "cannot be learned). Non-centred and vectorised (one plate over all transition rows). "
        "Inference is SVI with a mean-field `AutoNormal` guide by default, chosen by measurement "
        "against NUTS: SVI is several times faster and its posterior predictive agrees closely "
        "with the two NUTS chains, which mix well (times, ESS, R-hat and the agreement are in "
        f"[`transition_inference.md`]({FIGURES_LINK}/transition_inference.md)).")
    out += para(
        "In the predictor (`CASNSC(feature_set=\"casnsc3\", transition_model=\"bayes\")`) the "
        "weights are `w_j ∝ p(j | k_hat, c) P(observed | GP_k_hat,j)^beta` with `c` read at the "
        "prediction time; `beta` (grid 0-1, by Brier score) and a factor on the positional std "
        "(grid 1-16, by NLL) are fitted on an 80/20 split *of the training tracks only* (a copy "
        "of the estimator is fitted on the 80% and predicts the 20%).")
    md = inp["posterior_md"]
    held = _posterior_section(md, "Held-out transitions") if md else []
    if held:
        out += ["Held-out next-atom prediction on the synthetic data (5-fold CV by track; from "
                f"[`transition_posterior.md`]({FIGURES_LINK}/transition_posterior.md)):", ""]
        out += held + [""]
    out += para(
        "The posterior learns the signal effect: the context weights whose 90% interval "
        "excludes 0 sit almost all on the first crosswalk's light, and the posterior predictive "
        "follows the empirical frequencies at the two complementary signal phases (e.g. after "
        "approaching corner SW on its r curb, crossing S is likely when W is red and S green, "
        "and unlikely when W is green). Tables of the credible weights and of the predictive: "
        f"[`transition_posterior.md`]({FIGURES_LINK}/transition_posterior.md).")
    out += figure(inp, "transition_context_effect.png", "p(next atom | signal phase)",
                  "Posterior predictive p(next atom | atom, complementary signal phase) with 90% "
                  "bands; crosses: empirical frequencies, dotted: smoothed counts.")
    return out


def sec_marginal(inp: dict) -> list[str]:
    out = ["## Keeping the uncertainty over the source atom", ""]
    marg = inp["tables"].get("synthetic_bcasnsc3_marginal_source_table1.json")
    base = inp["tables"].get("synthetic_table1.json")
    out += para(
        "`CASNSC(feature_set=\"casnsc3\", transition_model=\"bayes\", marginalize_source=True)` "
        "rolls out the candidates of the top three source atoms of the tempered source "
        "posterior, each weighted by it, instead of those of the single most likely source. It "
        "was measured on the same folds as Table I and is **off by default**.")
    if marg is None:
        return out
    out += ["```python",
            "from bayes_casnsc import CASNSC",
            "from bayes_casnsc.data.spec import load_data_spec",
            "from bayes_casnsc.evaluation import cross_validate",
            "",
            "data = load_data_spec(\"synthetic\")",
            "res = cross_validate({\"B-CASNSC-3-marg\": lambda: CASNSC(",
            "    feature_set=\"casnsc3\", transition_model=\"bayes\", marginalize_source=True)},",
            "    data.tracks, data.scene, protocol=\"decision\", folds=5, seed=0,",
            "    dataset=data.name)",
            "res.table()  # -> results/synthetic_bcasnsc3_marginal_source_table1.json",
            "```", ""]
    rows = []
    try:
        rows.append(row_of(base, "B-CASNSC-3"))
    except Missing:
        pass
    rows += marg["rows"]
    out += [caption(marg, "synthetic_bcasnsc3_marginal_source_table1.json")
            + " The B-CASNSC-3 row is that of `synthetic_table1.json`, with today's defaults;"
            " the marginalised row was measured with the earlier ones (zero prior mean, no"
            " behaviours), so the two differ in more than the source marginalisation.", ""]
    out += result_table(rows, METRICS) + [""]

    def reading() -> list[str]:
        m = lambda k: val(marg, "B-CASNSC-3-marg", k)  # noqa: E731
        b = lambda k: val(base, "B-CASNSC-3", k)  # noqa: E731
        return para(
            f"It improves ECE ({num(m('ece'), 3)} against {num(b('ece'), 3)}) and NLL "
            f"({num(m('nll'), 2)} against {num(b('nll'), 2)}) but worsens Brier "
            f"({num(m('brier'), 3)} against {num(b('brier'), 3)}), accuracy "
            f"({num(m('accuracy_pct'), 1)}% against {num(b('accuracy_pct'), 1)}%) and FDE "
            f"({num(m('fde_m'), 2)} against {num(b('fde_m'), 2)} m), because the weight is "
            "spread over three times as many candidates; in the same run the route gap to the "
            "simulator's true probabilities was slightly worse too (not stored in the JSON).")

    out += note(reading)
    return out


def sec_ard() -> list[str]:
    out = ["## ARD relevance across feature sets", ""]
    out += para(
        "`bayes-casnsc ard --out out/ard` (or `python experiments/ard_relevance.py`) fits every "
        "feature set on the 218 training tracks and summarises the fitted ARD length scales of "
        "all GP motion patterns (median, IQR, relevance = 1/length scale) with a box-plot "
        "figure. Its output is not stored in `results/`, so no numbers are quoted here.")
    out += para(
        "What past runs showed: the `tr` signal code puts the signal phases 1 to 3 units apart, "
        "and most patterns fit a length scale along `tr` comparable to that spacing, i.e. they "
        "barely tell the phases apart. That is what the marginal likelihood should do: *within* "
        "one transition the walking direction depends on position, not on the light; the light "
        "decides *which* transition is taken. In CASNSC the light can then only act through "
        "where each transition GP has data along `tr`, which a long length scale smooths away. "
        "This is the main reason the context rows gain little over ASNSC, and the motivation "
        "for the Bayesian transition model.")
    return out


def sec_transfer_synthetic(inp: dict) -> list[str]:
    out = ["## Transfer to a new synthetic intersection", ""]
    out += para(
        "`python experiments/transfer_synthetic.py out/transfer` fits CVM, ASNSC, CASNSC-3, "
        "ASNSC-CV and B-CASNSC-3 on the default geometry (218 training tracks) and tests them "
        "on the simulator's second geometry (wider road, narrower sidewalk, larger corner "
        "radius, another rotation; decision cases), beside `Oracle`, the simulator's true "
        "route probabilities on the target. It writes `out/transfer/transfer.json`, stored as "
        "`results/transfer_synthetic.json`.")
    if "transfer_synthetic.json" not in inp["tables"]:
        out += para(
            "What a past run showed, without its numbers: ASNSC's GPs see positions they never "
            "saw, fall back to their zero prior mean and keep the initial heading, so ASNSC "
            "behaves like constant velocity. CASNSC-3 carries over: its features are "
            "corner-relative and its GPs predict velocities in the nearest corner's frame, so on "
            "the new intersection it was the best row on accuracy, MHD and AUC and got about "
            "half of the turning cases. With world-frame velocity targets (the paper's "
            "formulation, an earlier run of the same script) it did not carry over, because the "
            "two scenes are rotated against each other.")
    else:
        out += full_tables(inp["tables"]["transfer_synthetic.json"], "transfer_synthetic.json",
                           METRICS) + [""]
    return out


def sec_sind(inp: dict) -> list[str]:
    out = ["## Table I on SinD", ""]
    out += para(
        "Two public SinD recordings (Xu et al., ITSC 2022), read from `../shared/data/sind` "
        "(never copied into the repository): Chongqing `6_22_NR_1` (four pedestrian lights "
        "that switch together, an exclusive pedestrian phase) and Changchun "
        "`changchun_pudong_507_009` (two vehicle lights with complementary phases, no "
        "pedestrian lights). `bayes_casnsc.data.sind` reads the tracks and the light CSVs; "
        "`bayes_casnsc.scene.lanelet` turns the lanelet2 map into curbs, crosswalks (zebra "
        "pairs in Chongqing; Changchun draws none, so bands beyond its stop lines), corners and "
        "square corner zones clipped to the sidewalk. Which light governs which crosswalk is "
        "stored in `bayes_casnsc/data/sind_meta/<recording>.json` (for Changchun inferred from "
        "the light that is green when pedestrians step onto each crosswalk).")
    for rec in RECORDINGS:
        out += figure(inp, f"sind_{rec}_map.png", f"SinD {CITY[rec]} map",
                      f"{CITY[rec]} `{rec}` as imported, with all tracks "
                      "(`python experiments/sind_maps.py`): curbs (straight parts green, bends "
                      "brown), crosswalks with their signal, corner frames (e_l red, e_r blue), "
                      "corner zones dotted.")
    out += para(
        "Table I on each recording: 5-fold track-level CV, the `decision` protocol and the "
        "`sliding` protocol with its `straight` / `turning` strata "
        "(`bayes-casnsc reproduce --data sind:PATH --protocol decision|sliding`).")
    tabs = inp["tables"]
    for rec in RECORDINGS:
        for prot in PROTOCOLS:
            name = sind_name(rec, prot)
            out += [f"### {CITY[rec]} `{rec}`, {prot} protocol", ""]
            if name not in tabs:
                out += para(f"`results/{name}` is missing; run `{COMMANDS[name][1]}`.")
                continue
            out += full_tables(tabs[name], name, METRICS + [TIME]) + [""]
    out += ["### Reading the SinD results", ""]
    out += sind_notes(tabs)
    out += turning_section(inp.get("turning"))
    return out


def strata_of(fig: dict) -> dict:
    """``{data set name: {stratum: figures}}`` of a ``figures/`` note whose ``datasets`` list
    has ``name`` and ``strata``; a missing data set or stratum raises :class:`Missing` (a
    partial run, e.g. without SinD, leaves the notes that need it out)."""
    class _Strata(dict):
        def __missing__(self, key):
            raise Missing(f"stratum or data set {key!r}")

    return _Strata({d["name"]: _Strata(d["strata"]) for d in fig["datasets"]})


def figure_head(title: str, fig: dict | None, name: str, intro: str) -> list[str]:
    """A figure section's heading and first paragraph: ``intro``, or, without the figure,
    the paragraph that says ``figures/{name}`` is missing (:func:`missing_figure`)."""
    return [f"### {title}", ""] + (missing_figure(name) if fig is None else para(intro))


def missing_figure(name: str) -> list[str]:
    """The paragraph that stands for a missing ``figures/`` note: what writes it."""
    return para(f"`figures/{name}` is missing: it is the {FIGURE_COMMANDS[name]}; copy it "
                "into `experiments/figures/`.")


#: Display names of the hypotheses of ``experiments/turning_hypotheses.py``.
HYPOTHESIS_NAMES = {"crossing": "crossing", "curb_align": "curb alignment",
                    "any_curb": "any curb direction"}


def turning_section(fig: dict | None) -> list[str]:
    """``figures/turning_hypotheses.json``: which map hypotheses could be right where CVM is
    not, per data set and stratum."""
    out = figure_head(
        "What a map could add on the turning windows", fig, "turning_hypotheses.json",
        "A predictor gains on CVM only on windows where one of its candidates points the right "
        "way (within 40 degrees) when CVM's does not; no weighting can gain elsewhere. "
        "`python experiments/turning_hypotheses.py` counts, with no model fitted, how often "
        "hypotheses built from the observation and the map would be right there: `crossing` "
        "(walk to the near end of every crosswalk within reach and on along it), `curb "
        "alignment` (the nearest corner's curb direction closest to the heading) and `any curb "
        "direction` (any of the four: near chance, four directions 90 degrees apart cover 89% "
        "of the circle). Per stratum: windows (tracks), CVM right, then for each hypothesis "
        "`+gain` (right where CVM is wrong: the most a perfect weighting could add) and "
        "`-cost` (offered and wrong where CVM is right: where weight given to it loses); "
        "`offered` counts the windows that have the hypothesis (a crosswalk within reach).")
    if fig is None:
        return out
    hyps = [h for h in fig["hypotheses"] if h != "keep"]
    header = ["data", "stratum", "windows (tracks)", "CVM right"] + [
        f"{HYPOTHESIS_NAMES.get(h, h)}: offered, +gain / -cost" for h in hyps]
    body = []
    for ds in fig["datasets"]:
        for stratum in ("turning", "straight", "stopping"):
            st = ds["strata"].get(stratum)
            if st is None:
                continue
            body.append([f"`{ds['name']}` ({ds['protocol']})", stratum,
                         f"{st['windows']} ({st['tracks']})", str(st["keep_right"])] + [
                f"{st[h]['offered']}, +{st[h]['right_keep_wrong']} / -{st[h]['wrong_keep_right']}"
                for h in hyps])
    out += md_table(header, body) + [""]

    def reading() -> list[str]:
        by = strata_of(fig)
        lines = []
        for name, label in (("sind:6_22_NR_1", "Chongqing"),
                            ("sind:changchun_pudong_507_009", "Changchun")):
            t, s = by[name]["turning"], by[name]["straight"]
            lines += bullet(
                f"{label}: CVM misses {t['windows'] - t['keep_right']} of its "
                f"{t['windows']} turning windows ({t['tracks']} tracks). A crosswalk is within "
                f"reach on {t['crossing']['offered']} of the turning windows, and a crossing "
                f"candidate would be right on {t['crossing']['right_keep_wrong']} of those CVM "
                f"misses; curb alignment on {t['curb_align']['right_keep_wrong']}. A crosswalk "
                f"is also within reach on {s['crossing']['offered']} straight windows, where "
                f"weight on it loses on {s['crossing']['wrong_keep_right']}.")
        syn = by["synthetic"]["turning"]
        lines += bullet(
            f"The synthetic intersection, by contrast: crossing would be right on "
            f"{syn['crossing']['right_keep_wrong']} of the {syn['windows'] - syn['keep_right']} "
            "turning cases CVM misses, as its pedestrians turn only onto crosswalks, and the "
            "learned patterns find many of these routes (the turning stratum of the synthetic "
            "Table I).")
        lines += bullet(
            "So most turning windows that CVM misses on SinD are not pedestrians stepping onto "
            "a crosswalk within reach or straightening along a curb, and the map hypotheses "
            "tried here could add only a handful of windows, each at a cost on the straight "
            "windows. A turning win on these recordings has to come from "
            "candidates learned from more tracks that turn (more recordings), not from these "
            "hypotheses; with "
            + " and ".join(str(by[n]["turning"]["tracks"]) for n in
                           ("sind:6_22_NR_1", "sind:changchun_pudong_507_009"))
            + " tracks in the turning strata, its track-clustered interval is wide in any "
            "case.")
        return lines

    out += note(reading) + [""]
    return out


def sind_notes(tabs: dict) -> list[str]:
    cq_d, cq_s = (tabs.get(sind_name(RECORDINGS[0], p)) for p in PROTOCOLS)
    cc_d, cc_s = (tabs.get(sind_name(RECORDINGS[1], p)) for p in PROTOCOLS)
    out: list[str] = []

    def share(data: dict) -> str:
        n = val(data, "CVM", "n_cases", "turning")
        return num(100.0 * n / data["n_cases"], 0)

    def n1() -> list[str]:
        return bullet(
            "**The decision protocol finds few cases on SinD, and constant velocity gets them "
            f"right.** Only {cq_d['n_cases'] if cq_d else '?'} (Chongqing) and "
            f"{cc_d['n_cases'] if cc_d else '?'} (Changchun) tracks enter a corner zone from "
            "outside with 2.5 s observed and 5 s ahead (most Changchun tracks start on the curb "
            f"already inside a zone); CVM scores {num(val(cq_d, 'CVM', 'accuracy_pct'), 0)}% and "
            f"{num(val(cc_d, 'CVM', 'accuracy_pct'), 0)}% on them. The cases where context "
            "should matter are the sliding protocol's `turning` windows "
            f"({share(cq_s)}% of the windows in Chongqing, {share(cc_s)}% in Changchun), where "
            f"CVM scores {num(val(cq_s, 'CVM', 'accuracy_pct', 'turning'), 0)}% and "
            f"{num(val(cc_s, 'CVM', 'accuracy_pct', 'turning'), 0)}%.")

    def n2() -> list[str]:
        a = lambda d, m, s=None: num(val(d, m, "accuracy_pct", s), 1)  # noqa: E731
        return bullet(
            "**The paper's rows stay below CVM; the project's rows reach it.** CASNSC-3 scores "
            f"{a(cq_s, 'CASNSC-3')}% (Chongqing) and {a(cc_s, 'CASNSC-3')}% (Changchun) over "
            f"the sliding windows against CVM's {a(cq_s, 'CVM')}% and {a(cc_s, 'CVM')}%, and "
            f"loses most on straight windows ({a(cq_s, 'CASNSC-3', 'straight')}% and "
            f"{a(cc_s, 'CASNSC-3', 'straight')}% against {a(cq_s, 'CVM', 'straight')}% and "
            f"{a(cc_s, 'CVM', 'straight')}%); ASNSC and CASNSC-1/2 behave alike. B-CASNSC-3 "
            f"(the project's model) scores {a(cq_s, 'B-CASNSC-3')}% and "
            f"{a(cc_s, 'B-CASNSC-3')}%, and ASNSC-CV (no map) {a(cq_s, 'ASNSC-CV')}% and "
            f"{a(cc_s, 'ASNSC-CV')}%: keeping on is one of their candidates and the behaviour "
            "categorical gives it most of the weight on straight windows. Paired on the same "
            "windows (track-clustered bootstrap): in Chongqing, "
            + paired_sentence(cq_s, "B-CASNSC-3") + " In Changchun, "
            + paired_sentence(cc_s, "B-CASNSC-3")
            + f" ({val(cq_s, 'CVM', 'n_cases', 'turning')} and "
            f"{val(cc_s, 'CVM', 'n_cases', 'turning')} turning windows.)")

    def n3() -> list[str]:
        return bullet(
            "**What limits it, as far as we can tell** (past readings, not stored in a JSON): (1) "
            "too little data per transition: a fold trains on four fifths of a few dozen "
            "tracks, against a 24-atom dictionary, so the Bayesian transition model sees only a "
            "few dozen transition rows and a handful of sources with two or more candidates; "
            "(2) with so few tracks the GP motion patterns cover little of the intersection, so "
            "straight walkers are pulled towards the few patterns that exist (the loss on "
            "straight windows); (3) the features are not the bottleneck yet: the Bayesian model "
            "with the signal features finds no credible signal effect on either recording "
            "(every 90% interval of `w` contains 0, and its posterior predictive stays close to "
            "the smoothed counts; `model.transition_model_.summary_markdown()` on a model "
            "fitted on the recording shows it). The posterior *shrinks to the counts*, which is "
            "what it should do with this little evidence.")

    def n4() -> list[str]:
        b = lambda d, m, k: val(d, m, k)  # noqa: E731
        return bullet(
            "**B-CASNSC-3 is sharper in likelihood, CVM better calibrated in its weights.** "
            "B-CASNSC-3's mixture NLL is below CVM's on the sliding windows "
            f"({num(b(cq_s, 'B-CASNSC-3', 'nll'), 2)} against {num(b(cq_s, 'CVM', 'nll'), 2)} "
            f"nats/step in Chongqing, {num(b(cc_s, 'B-CASNSC-3', 'nll'), 2)} against "
            f"{num(b(cc_s, 'CVM', 'nll'), 2)} in Changchun; CASNSC-3's are "
            f"{num(b(cq_s, 'CASNSC-3', 'nll'), 1)} and {num(b(cc_s, 'CASNSC-3', 'nll'), 1)}): the "
            "inner-split fit scales the positional std and tempers the likelihood. Its ECE "
            f"({num(b(cq_s, 'B-CASNSC-3', 'ece'), 3)} and {num(b(cc_s, 'B-CASNSC-3', 'ece'), 3)}) "
            f"stays above CVM's ({num(b(cq_s, 'CVM', 'ece'), 3)} and "
            f"{num(b(cc_s, 'CVM', 'ece'), 3)}): with one candidate of weight 1, CVM's "
            "confidence is its accuracy on these mostly straight windows, while keeping on and "
            "a straight pattern are near duplicates of which only the closer counts as correct.")

    for fn in (n1, n2, n3, n4):
        lines = note(fn)
        if lines:
            out += lines
    return out + [""]


def sec_sind_transfer(inp: dict) -> list[str]:
    out = ["## Across the two SinD intersections", ""]
    out += para(
        "CASNSC-3 and B-CASNSC-3 predict from "
        "scene-relative features only (and B-CASNSC-3's behaviours from the pedestrian's own "
        "motion, and the nearest corner where its training labels show that it predicts "
        "them), so a model fitted on one intersection can be applied "
        "to the other: `python experiments/transfer_sind.py out/transfer_sind` (sliding "
        "protocol, every window of the target recording; `bayes-casnsc transfer` does the "
        "same for any two data specs).")
    tabs = inp["tables"]
    for a, b in ((0, 1), (1, 0)):
        src, dst = RECORDINGS[a], RECORDINGS[b]
        name = transfer_name(src, dst)
        out += [f"### Fitted on {CITY[src]}, tested on {CITY[dst]}", ""]
        if name not in tabs:
            out += para(f"`results/{name}` is missing; run `{COMMANDS[name][1]}`.")
            continue
        out += full_tables(tabs[name], name, METRICS) + [""]

    def reading() -> list[str]:
        lines = []
        for x, y in ((0, 1), (1, 0)):
            t = tabs.get(transfer_name(RECORDINGS[x], RECORDINGS[y]))
            lines += bullet(
                f"Fitted on {CITY[RECORDINGS[x]]}, tested on {CITY[RECORDINGS[y]]}: "
                + paired_sentence(t, "B-CASNSC-3")
                + f" CASNSC-3 (count weights): {num(val(t, 'CASNSC-3', 'accuracy_pct'), 1)}% "
                f"against CVM's {num(val(t, 'CVM', 'accuracy_pct'), 1)}%." + map_free(t))
        return lines

    def map_free(t: dict) -> str:
        try:
            return (" ASNSC-CV (no map): "
                    f"{num(val(t, 'ASNSC-CV', 'accuracy_pct'), 1)}%, top-candidate FDE "
                    f"{num(val(t, 'ASNSC-CV', 'fde_m'), 2)} m against CVM's "
                    f"{num(val(t, 'CVM', 'fde_m'), 2)} m.")
        except Missing:
            return ""

    out += note(reading) + [""]
    return out


def mean_fit(data: dict | None, method: str) -> float:
    """The mean fit time (s) of ``method``'s row."""
    return val(data, method, "fit_time_s")


def paired_block(tabs: dict, name: str) -> list[str]:
    """The full tables of result file ``name`` and its paired differences against CVM (or
    the command that makes it, when missing)."""
    if name not in tabs:
        return para(f"`results/{name}` is missing; run `{COMMANDS[name][1]}`.")
    return full_tables(tabs[name], name, METRICS) + [""] + paired_table(tabs[name]) + [""]


def sec_pooled(inp: dict) -> list[str]:
    out = ["## Pooling the two SinD intersections", ""]
    out += para(
        "Each recording cross-validated as in Table I (the same folds, seed and test windows), "
        "but every training fold pooled with all the tracks of the other recording: the two "
        "scenes laid side by side in one (`bayes_casnsc.data.pooling.pool_scenes`; "
        "`cross_validate(extra_train=...)`). `B-CASNSC-3` keeps its world-frame dictionary (a "
        "grid over both intersections: each keeps its own atoms, while the GP patterns, the "
        "transition model and the behaviour categorical read corner-relative features and "
        "pool); `B-CASNSC-3 corner frame` (`frame=\"corner\"`) learns the atoms in each "
        "sample's nearest-corner frame, so that the eight corners share atoms and transition "
        "counts. `python experiments/pooled_sind.py out/pooled_sind`.")
    tabs = inp["tables"]
    for a, b in ((0, 1), (1, 0)):
        name = f"pooled_{RECORDINGS[a]}_sliding.json"
        out += [f"### {CITY[RECORDINGS[a]]} `{RECORDINGS[a]}`, trained with "
                f"{CITY[RECORDINGS[b]]} pooled", ""]
        out += paired_block(tabs, name)

    def reading() -> list[str]:
        lines = []
        for rec in RECORDINGS:
            t = tabs.get(f"pooled_{rec}_sliding.json")
            alone = tabs.get(f"ablation_{rec}_sliding.json")
            now = row_of(alone, "B-CASNSC-3").get("defaults")
            for m in ("B-CASNSC-3", "B-CASNSC-3 corner frame"):
                then = ("" if current_row(row_of(alone, m), now)
                        else ", measured with the previous default")
                lines += bullet(
                    f"{CITY[rec]}, pooled: " + paired_sentence(t, m)
                    + f" ECE {num(val(t, m, 'ece'), 3)}; trained on {CITY[rec]} alone "
                    f"(the ablation{then}) {num(val(alone, m, 'accuracy_pct'), 1)}%, turning "
                    f"{num(val(alone, m, 'accuracy_pct', 'turning'), 1)}%, FDE "
                    f"{num(val(alone, m, 'fde_m'), 2)} m, ECE {num(val(alone, m, 'ece'), 3)}.")
        return lines

    out += note(reading) + [""]
    out += para(
        "Lab note (2026-12-17). Pooling the other intersection does not make B-CASNSC-3 better "
        "than training on the recording alone: in Chongqing the turning interval still "
        "includes zero, Changchun's turning windows are unchanged, and the top-candidate FDE "
        "rises a little in both (the other intersection's patterns compete with the home "
        "ones on straight windows). Twice the tracks is not the missing ingredient, as far as "
        "two intersections can show; what limits the turning windows is discussed in [the SinD "
        "readings](#reading-the-sind-results).")
    return out


def paired_sentence(t: dict | None, method: str) -> str:
    """``method`` against CVM in words: accuracy, turning accuracy, FDE and NLL differences
    with their intervals."""
    d = lambda k, s=None: paired_val(t, method, k, s)  # noqa: E731
    acc, tur, fde, nll = d("accuracy_pct"), d("accuracy_pct", "turning"), d("fde_m"), d("nll")

    def iv(p, nd):
        r = [round(v, nd) + 0.0 for v in (p["diff"], *p["ci95"])]  # + 0.0: no "-0.00"
        return f"{r[0]:+.{nd}f} [{r[1]:+.{nd}f}, {r[2]:+.{nd}f}]"

    lo, hi = round(tur["ci95"][0], 2), round(tur["ci95"][1], 2)
    sig = ("a gain whose interval excludes zero" if lo > 0 else
           "a loss whose interval excludes zero" if hi < 0 else
           "no difference on any window" if lo == hi == 0 else
           "an interval that includes zero")
    return (f"{method} against CVM, accuracy {iv(acc, 2)} points, top-candidate FDE "
            f"{iv(fde, 3)} m, mixture NLL {iv(nll, 2)}; on turning windows {iv(tur, 2)} points, "
            f"{sig}.")


def sec_prior_mean(inp: dict) -> list[str]:
    out = ["## The constant-velocity prior mean on SinD", ""]
    out += para(
        "`CASNSC(prior_mean=\"constant_velocity\")` fits every GP pattern on the residuals of "
        "the unit velocities from the heading a prediction would start from at that sample, "
        "so a pattern's mean is the pedestrian's own heading where the pattern has no data "
        "(the paper's zero mean makes the direction follow the kernel tail of the nearest "
        "training points there). `python experiments/prior_mean_sind.py out/prior_mean_sind`: "
        "CVM, CASNSC-3 and CASNSC-3-CV (count transition model), B-CASNSC-3 and B-CASNSC-3-CV "
        "(Bayesian transition model, tempered) on the project's 5 folds, sliding windows. The "
        "rows without the prior mean reproduce those of the Table I files above.")
    tabs = inp["tables"]
    for rec in RECORDINGS:
        name = f"prior_mean_{rec}_sliding.json"
        out += [f"### {CITY[rec]} `{rec}`", ""]
        if name not in tabs:
            out += para(f"`results/{name}` is missing; run `{COMMANDS[name][1]}`.")
            continue
        out += full_tables(tabs[name], name, METRICS) + [""]

    def reading() -> list[str]:
        a = lambda d, m, s=None: num(val(d, m, "accuracy_pct", s), 1)  # noqa: E731
        f = lambda d, m: num(val(d, m, "fde_m"), 2)  # noqa: E731
        t = tabs[f"prior_mean_{RECORDINGS[0]}_sliding.json"]
        u = tabs[f"prior_mean_{RECORDINGS[1]}_sliding.json"]
        return para(
            "The prior mean removes most of the gap to CVM on both recordings: CASNSC-3-CV is "
            f"at {a(t, 'CASNSC-3-CV')}% (Chongqing) and {a(u, 'CASNSC-3-CV')}% (Changchun) "
            f"against CVM's {a(t, 'CVM')}% and {a(u, 'CVM')}% (CASNSC-3: "
            f"{a(t, 'CASNSC-3')}%, {a(u, 'CASNSC-3')}%), with a top-candidate FDE of "
            f"{f(t, 'CASNSC-3-CV')} / {f(u, 'CASNSC-3-CV')} m against CVM's {f(t, 'CVM')} / "
            f"{f(u, 'CVM')} m. On turning windows it is at "
            f"{a(t, 'CASNSC-3-CV', 'turning')}% against {a(t, 'CVM', 'turning')}% (Chongqing) "
            f"and {a(u, 'CASNSC-3-CV', 'turning')}% against {a(u, 'CVM', 'turning')}% "
            "(Changchun), with overlapping intervals. With count weights the mixture NLL stays "
            f"far above CVM's ({num(val(t, 'CASNSC-3-CV', 'nll'), 2)} against "
            f"{num(val(t, 'CVM', 'nll'), 2)} on Chongqing); the tempered Bayesian transition "
            f"model brings it to {num(val(t, 'B-CASNSC-3-CV', 'nll'), 2)} and "
            f"{num(val(u, 'B-CASNSC-3-CV', 'nll'), 2)} (CVM {num(val(t, 'CVM', 'nll'), 2)} and "
            f"{num(val(u, 'CVM', 'nll'), 2)}), still above. Parity, not yet a win. These files "
            "were written before the strata came from the ground truth: their strata use the "
            "last-0.5 s heading, CVM's own estimator, so CVM is 100% on straight windows by "
            "construction ([the ablation](#the-projects-model-and-its-ablation) has the "
            "ground-truth strata).")

    out += note(reading)
    return out


PAIRED_COLS = [("accuracy_pct", "Δ accuracy (points)", 1), ("fde_m", "Δ FDE (m)", 2),
               ("nll", "Δ NLL", 2), ("brier", "Δ Brier", 3)]


def paired_cell(p: dict | None, nd: int) -> str:
    if not p:
        return "–"
    lo, hi = p["ci95"]
    return f"{p['diff']:+.{nd}f} [{lo:+.{nd}f}, {hi:+.{nd}f}]"


def paired_table(data: dict) -> list[str]:
    """Each row's paired difference against CVM (all cases and per stratum), from the
    ``paired`` field of a Table I file."""
    rows = [r for r in data["rows"] if r.get("paired")]
    if not rows:
        return []
    strata = sorted({s for r in rows for s in r["paired"].get("strata", {})})
    body = []
    for r in rows:
        for st, p in [("all", r["paired"])] + [(x, r["paired"]["strata"].get(x))
                                              for x in strata]:
            if p:
                body.append([r["method"], st, str(p["n_cases"])]
                            + [paired_cell(p.get(k), nd) for k, _, nd in PAIRED_COLS])
    return (["**paired differences against CVM** (method − CVM on the same cases; 95% "
             "bootstrap interval over tracks)", ""]
            + md_table(["Method", "stratum", "n"] + [c[1] for c in PAIRED_COLS], body))


def paired_val(data: dict | None, method: str, key: str, stratum: str | None = None) -> dict:
    r = row_of(data, method)
    p = r.get("paired")
    if p is not None and stratum is not None:
        p = p.get("strata", {}).get(stratum)
    if not p or not p.get(key):
        raise Missing(f"paired {method}/{stratum}/{key}")
    return p[key]


#: The ablation rows' default changes, oldest first: the ``defaults`` stamp of the rows
#: measured after each (``experiments/ablation.py: DEFAULTS``; rows without one predate the
#: first), and the rows that the change does not reach (they set what it changed, or do not
#: read it).
DEFAULT_CHANGES = (
    ("2026-12-17: behaviour_context chosen on the labelled windows",
     ("CVM", "Oracle", "ASNSC", "CASNSC-3", "ASNSC-CV", "B-CASNSC-3 -behaviours",
      "B-CASNSC-3 motion-only behaviours", "B-CASNSC-3 corner behaviour context")),
    ("2026-12-17: rollout_speed and speed_spread chosen on the inner split",
     ("CVM", "Oracle", "ASNSC", "CASNSC-3", "ASNSC-CV", "B-CASNSC-3 mean speed",
      "B-CASNSC-3 chord speed", "B-CASNSC-3 chord speed spread",
      "B-CASNSC-3 chord speed observed spread", "B-CASNSC-3 auto speed observed spread")),
)
#: The row the variants measured before the last change are compared with: the previous
#: default, which it holds fixed.
BASE = "B-CASNSC-3 mean speed"


def versus(t: dict | None, m: str, label: str = "", fde: bool = False,
           against: str = "against") -> str:
    """``m``'s accuracy (turning)[, FDE], NLL and ECE in table ``t`` against :data:`BASE`'s:
    ``"{label}A% (turning T%), NLL n, ECE e {against} A% (T%), n, e"``."""
    def figs(r: str, named: bool) -> list[str]:
        """The figures of row ``r``, each named (``m``'s) or bare (:data:`BASE`'s)."""
        name = (lambda k: k + " ") if named else (lambda k: "")
        out = [f"{label if named else ''}{num(val(t, r, 'accuracy_pct'), 1)}% "
               f"({name('turning')}{num(val(t, r, 'accuracy_pct', 'turning'), 1)}%)"]
        if fde:
            out.append(f"{name('FDE')}{num(val(t, r, 'fde_m'), 2)} m")
        return out + [f"{name('NLL')}{num(val(t, r, 'nll'), 2)}",
                      f"{name('ECE')}{num(val(t, r, 'ece'), 3)}"]

    return ", ".join(figs(m, True)) + f" {against} " + ", ".join(figs(BASE, False))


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


def sec_ablation(inp: dict) -> list[str]:
    out = ["## The project's model and its ablation", ""]
    out += para(
        "B-CASNSC-3 is the project's model: CASNSC-3 features, the Pyro transition model, the "
        "prior mean of the GP patterns chosen on held-out training tracks (`prior_mean=\"auto\"`: "
        "constant velocity or zero, by the one-standard-error rule on the held-out accuracy "
        "and then the mixture NLL, `bayes_casnsc/casnsc/selection.py`), the speed the "
        "pattern candidates are rolled out at and the speed error in their std chosen with "
        "it by the same rule on the same held-out cases (`rollout_speed=\"auto\"`: the "
        "paper's mean observed speed or constant velocity's chord speed; "
        "`speed_spread=\"auto\"`: none or the observed one; `" + BASE + "` fixes the paper's "
        "speed and no spread, the default before the second change of 2026-12-17; "
        "`B-CASNSC-3 CV mean` "
        "fixes the constant-velocity mean, and the `-...` rows switch one component off from "
        "it) and two behaviours beside the patterns, keeping on at constant velocity and decelerating "
        "to a stop, whose probabilities come from a Pyro categorical over (keep, wait, "
        "pattern) conditioned on the observed speed, acceleration and turn and, where they "
        "predict the labels of held-out training tracks better (the one-standard-error rule "
        "on cross-fitted log scores, `bayes_casnsc/behaviours/selection.py`), the nearest "
        "corner's signals and curb distances (`bayes_casnsc/behaviours/`). That categorical "
        "is fitted on the windows of "
        "held-out training tracks, labelled with the evaluation's own correct-candidate rule "
        "over the behaviours and the patterns of a model that did not see the track. "
        "ASNSC-CV is ASNSC with the prior mean and keep-going (no map needed). The strata "
        "are read from the ground truth only: `stopping` (true future mean speed below "
        "0.3 m/s), else `turning` (the true future chord more than 30 deg from the observed "
        "chord) or `straight`. Every row uses the estimator's defaults (`n_atoms=\"auto\"`: "
        "one atom per four training tracks). `python experiments/ablation.py out/ablation`.")
    tabs = inp["tables"]
    for name in ABLATION_FILES + ["oracle_synthetic_decision.json"]:
        if name.startswith("oracle"):
            out += ["### The route oracle on the synthetic intersection", ""]
            out += para(
                "`Oracle` weights one candidate per first-decision route by the simulator's "
                "true route probabilities (the route taken is its true future, the others walk "
                "their nominal centre lines): the best a predictor of the route can reach in "
                "expectation, on the same folds and cases as the synthetic rows above "
                "(`python experiments/oracle_synthetic.py out/oracle`).")
            if name in tabs:
                out += full_tables(tabs[name], name, METRICS) + [""]
            else:
                out += para(f"`results/{name}` is missing; run `{COMMANDS[name][1]}`.")
            continue
        title = ("Synthetic intersection, decision protocol" if "synthetic" in name else
                 f"{CITY[name[9:-13]]} `{name[9:-13]}`, sliding protocol")
        out += [f"### {title}", ""]
        out += paired_block(tabs, name)

    def reading() -> list[str]:
        lines = []
        for rec in RECORDINGS:
            t = tabs.get(f"ablation_{rec}_sliding.json")
            lines += bullet(
                f"{CITY[rec]}: " + paired_sentence(t, "B-CASNSC-3")
                + f" ECE {num(val(t, 'B-CASNSC-3', 'ece'), 3)} "
                f"(CVM {num(val(t, 'CVM', 'ece'), 3)}; the previous default `{BASE}` "
                f"{num(val(t, BASE, 'ece'), 3)}, without the behaviours "
                f"{num(val(t, 'B-CASNSC-3 -behaviours', 'ece'), 3)}).")
        return lines

    def synthetic() -> list[str]:
        t = tabs.get("ablation_synthetic_decision.json")
        o = tabs.get("oracle_synthetic_decision.json")
        a = lambda d, m: num(val(d, m, "accuracy_pct"), 1)  # noqa: E731
        try:
            oracle = a(t, "Oracle")
        except Missing:
            oracle = a(o, "Oracle")
        return bullet(
            f"Synthetic intersection, decision protocol: B-CASNSC-3 {a(t, 'B-CASNSC-3')}% "
            f"(ECE {num(val(t, 'B-CASNSC-3', 'ece'), 3)}; with the constant-velocity mean "
            f"fixed {a(t, 'B-CASNSC-3 CV mean')}%, ECE "
            f"{num(val(t, 'B-CASNSC-3 CV mean', 'ece'), 3)}), ASNSC-CV {a(t, 'ASNSC-CV')}%, "
            f"CVM {a(t, 'CVM')}%; the route oracle reaches {oracle}% on the same cases.")

    def one(m: str, keys: list[tuple[str, str, int, str]], t: dict, where: str) -> str:
        """``m``'s figures ``keys`` (label, key, digits, unit) in table ``t`` against the
        default's and CVM's FDE."""
        mine = ", ".join(f"{lab} {num(val(t, m, k), nd)}{u}" for lab, k, nd, u in keys)
        base = ", ".join(f"{num(val(t, BASE, k), nd)}{u}" for _, k, nd, u in keys)
        return f"{where} {mine} against {base} (CVM FDE {num(val(t, 'CVM', 'fde_m'), 3)} m)"

    def across_default(m: str, keys: list[tuple[str, str, int, str]]) -> list[str]:
        """:func:`one` for each direction of the transfer between the two recordings."""
        return [one(m, keys, tabs.get(transfer_name(RECORDINGS[x], RECORDINGS[y])),
                    f"{CITY[RECORDINGS[x]]} to {CITY[RECORDINGS[y]]}")
                for x, y in ((0, 1), (1, 0))]

    def beside_default(m: str, keys: list[tuple[str, str, int, str]]
                       ) -> tuple[list[str], list[str]]:
        """:func:`one` within each SinD recording, and across the two."""
        within = [one(m, keys, tabs.get(f"ablation_{rec}_sliding.json"), CITY[rec])
                  for rec in RECORDINGS]
        return within, across_default(m, keys)

    def motion_only() -> list[str]:
        m = "B-CASNSC-3 motion-only behaviours"
        within, across = beside_default(m, [("FDE", "fde_m", 3, " m"), ("ECE", "ece", 3, "")])
        return bullet(
            f"`{m}` (`behaviour_context=()`: the behaviour categorical reads the observed "
            "motion only, as ASNSC-CV's, not the nearest corner's signals and curb distances): "
            "within a recording it changes little (" + "; ".join(within) + "). Across the two "
            "intersections (`python experiments/transfer_sind.py`): " + "; ".join(across)
            + ". The default reaches the same by a rule on its training data (below).")

    def corner_frame() -> list[str]:
        m = "B-CASNSC-3 corner frame"
        parts = []
        for rec in RECORDINGS:
            t = tabs.get(f"ablation_{rec}_sliding.json")
            parts.append(f"{CITY[rec]} " + versus(t, m, "accuracy ", fde=True))
        t = tabs.get("ablation_synthetic_decision.json")
        syn = (f"on the synthetic intersection {num(val(t, m, 'accuracy_pct'), 1)}% against "
               f"{num(val(t, BASE, 'accuracy_pct'), 1)}% (FDE "
               f"{num(val(t, m, 'fde_m'), 2)} m against {num(val(t, BASE, 'fde_m'), 2)} m)")
        return bullet(
            f"`{m}` (`frame=\"corner\"`: the dictionary's grid in each sample's nearest-corner "
            "frame, so that the four corners share atoms and transition counts): within a SinD "
            "recording the same accuracy with a lower NLL and ECE and a slightly larger FDE ("
            + "; ".join(parts) + "); " + syn + ", between the `CV mean` row and the default on "
            "both strata (so the folds' prior-mean choices likely differ; not analysed "
            "further). The default stays the world frame; pooling two intersections is "
            "measured [above](#pooling-the-two-sind-intersections).")

    every_ablation = [(f"ablation_{rec}_sliding.json", CITY[rec]) for rec in RECORDINGS] + [
        ("ablation_synthetic_decision.json", "synthetic")]

    def earlier() -> list[str]:
        """The rows of each ablation file measured before its B-CASNSC-3 row's defaults."""
        parts = []
        for name, where in every_ablation:
            t = tabs.get(name)
            now = row_of(t, "B-CASNSC-3").get("defaults")
            old = [r["method"] for r in t["rows"] if not current_row(r, now)]
            if now and old:
                parts.append(f"{where}: " + ", ".join(f"`{m}`" for m in old))
        if not parts:
            return []
        return bullet(
            "Rows measured with an earlier default (each row's `defaults` names the one it "
            "was measured with), not rerun since: " + "; ".join(parts) + ". They are "
            "comparable with each other, with CVM (same folds and cases) and with `" + BASE
            + "` (the default they were measured with, the paper's mean speed and no speed "
            "spread, held fixed), and the notes below compare them with it; they are not "
            "comparable with the default's row.")

    def against_default(m: str, label: str = "") -> list[str]:
        """Per ablation file: ``m``'s accuracy (turning), NLL and ECE against :data:`BASE`'s."""
        parts = []
        for name, where in every_ablation:
            t = tabs.get(name)
            parts.append(f"{where} " + versus(t, m, label))
        return parts

    def turns() -> list[str]:
        m = "B-CASNSC-3 +turns"
        parts = against_default(m, "accuracy ")
        return bullet(
            f"`{m}` (`behaviours=(\"keep\", \"wait\", \"left\", \"right\")`: two more "
            "categories, turning left and right at constant speed, with the angle and time "
            "constant fitted on the training windows that turn and a signed turn among the "
            "categorical's features): a lower NLL and ECE everywhere and a lower accuracy on "
            "every data set, on SinD's turning windows too (" + "; ".join(parts) + "). The "
            "turns take a share of the weight on windows where the pedestrian walks on (the "
            "straight stratum loses most, see the tables): from the observed motion and the "
            "corner's context the categorical does not tell when a turn comes. Measured and "
            "left off.")

    def row_figs(t: dict, r: str, ece: bool = False, paired: bool = False) -> str:
        """Row ``r``'s accuracy (turning[, its paired difference against CVM]), FDE, NLL[,
        ECE] in table ``t``."""
        turning = f"turning {num(val(t, r, 'accuracy_pct', 'turning'), 1)}%"
        if paired:
            turning += (", paired against CVM "
                        + paired_cell(paired_val(t, r, "accuracy_pct", "turning"), 1))
        out = (f"{num(val(t, r, 'accuracy_pct'), 1)}% ({turning}), FDE "
               f"{num(val(t, r, 'fde_m'), 3)} m, NLL {num(val(t, r, 'nll'), 2)}")
        return out + (f", ECE {num(val(t, r, 'ece'), 3)}" if ece else "")

    def against_today(m: str, files, **kw) -> list[str]:
        """Per ablation file: ``m``'s :func:`row_figs` against the default row's (rows
        measured with today's defaults)."""
        return [f"{where} {row_figs(tabs.get(name), m, **kw)} against "
                f"{row_figs(tabs.get(name), 'B-CASNSC-3', **kw)}" for name, where in files]

    def curb_transitions() -> list[str]:
        m = "B-CASNSC-3 curb transitions"
        parts = against_today(m, every_ablation)
        return bullet(
            f"`{m}` (`transition_features=(\"signals\", \"curbs\")`: the transition model "
            "also reads the curb distances at the transition, which predicted the next atom "
            "of held-out synthetic tracks better, see [the Bayesian transition "
            "model](#the-bayesian-transition-model-b-casnsc); measured with today's defaults, "
            "so against the default's row): " + "; ".join(parts) + ". Better next-atom "
            "log scores did not give better predictions: on the synthetic decision cases the "
            "turning accuracy and the NLL got worse, on SinD nothing moved beyond the "
            "third digit (not analysed further). Measured and left off.")

    def patterns_only() -> list[str]:
        m, d = "B-CASNSC-3 patterns only", "B-CASNSC-3"
        parts = against_today(m, every_ablation, ece=True)
        syn, z = tabs.get("ablation_synthetic_decision.json"), "B-CASNSC-3 -prior-mean"
        zero = ""
        if z in {r["method"] for r in syn["rows"]}:
            same = all(val(syn, z, k) == val(syn, d, k) for k in ("accuracy_pct", "nll", "ece"))
            zero = ("; nor is it the prior mean: the `-prior-mean` row (the zero mean fixed) "
                    + ("gives the default's synthetic figures exactly, so `prior_mean=\"auto\"` "
                       "chose the zero mean on every synthetic fold" if same else
                       f"gives {row_figs(syn, z, ece=True)} on the synthetic cases"))
        return bullet(
            f"`{m}` (`behaviours=()`: no keep and no wait, every other default as today's; "
            "the `-behaviours` row switches them off from the `CV mean` row): "
            + "; ".join(parts) + ". The behaviours buy the mixture's NLL and calibration "
            "everywhere and the FDE on SinD, and cost a point of accuracy on the synthetic "
            "decision cases, where keep dilutes the turns. Without them the synthetic "
            "accuracy stays below the 63.9% of the earlier defaults' B-CASNSC-3 ([the "
            "calibration run](#calibration-and-the-true-route-probabilities)), whose ECE was "
            "higher (0.041): how much of such a gap the sharpness of the weights alone makes "
            "is measured [below](#accuracy-against-the-sharpness-of-the-weights)" + zero + ".")

    def five_folds() -> list[str]:
        m, d = "B-CASNSC-3 five held-out folds", "B-CASNSC-3"
        sind = every_ablation[:len(RECORDINGS)]
        parts = against_today(m, sind, paired=True)
        fit = [f"{where} {num(mean_fit(tabs.get(name), m), 1)} s against "
               f"{num(mean_fit(tabs.get(name), d), 1)} s" for name, where in sind]
        return bullet(
            f"`{m}` (`held_out_folds=5`: five cross-fitted inner models instead of one 80/20 "
            "split, so that every training track, not a fifth of them, labels the behaviour "
            "categorical and enters the tempering; SinD only): " + "; ".join(parts)
            + ". Five times the labelled windows left the turning windows where they were and "
            "moved the FDE and the NLL by a few hundredths, not all the same way; the mean "
            "fit per fold took " + ", ".join(fit) + " (separate runs of the ablation, the "
            "default's before the lighter labels of the lab note below). Measured and left "
            "off: the default stays one split.")

    def corner_context() -> list[str]:
        m = "B-CASNSC-3 corner behaviour context"
        within = []
        for name, where in every_ablation:
            t = tabs.get(name)
            within.append(f"{where} {num(val(t, m, 'accuracy_pct'), 1)}% and FDE "
                          f"{num(val(t, m, 'fde_m'), 2)} m against the previous default's "
                          f"{num(val(t, BASE, 'accuracy_pct'), 1)}% and "
                          f"{num(val(t, BASE, 'fde_m'), 2)} m")
        _, across = beside_default(m, [("FDE", "fde_m", 2, " m")])
        fit = num(mean_fit(tabs.get(f"ablation_{RECORDINGS[0]}_sliding.json"), m), 1)
        base = num(mean_fit(tabs.get(f"ablation_{RECORDINGS[0]}_sliding.json"), BASE), 1)
        return bullet(
            f"`{m}` (`behaviour_context=(\"signals\", \"curbs\")`: the categorical always "
            "reads the nearest corner's signals and curb distances, the default before "
            "2026-12-17; the default now reads them only where they predict the labels of "
            "held-out training tracks by more than one standard error: fitted on either "
            "whole recording, and on Chongqing's folds, it chose the motion only, its rows "
            "there equal the `motion-only behaviours` rows): within a data set it changes "
            "little ("
            + "; ".join(within) + "); across the two intersections it is what went wrong ("
            + "; ".join(across) + "). "
            f"The choice costs little: the mean fit per Chongqing fold took {base} s against "
            f"{fit} s for this row (separate runs of the ablation).")

    def chord_speed() -> list[str]:
        m = "B-CASNSC-3 chord speed"
        within, across = beside_default(m, [("FDE", "fde_m", 3, " m"), ("NLL", "nll", 2, ""),
                                            ("ECE", "ece", 3, "")])
        return bullet(
            f"`{m}` (`rollout_speed=\"chord\"`: the pattern candidates rolled out at the "
            "constant-velocity model's speed over the last 0.5 s, as the keep behaviour is, "
            "instead of the paper's mean speed of the observed moving samples; tried because "
            "a pedestrian who slows down is rolled out too far by the mean): within a "
            "recording " + "; ".join(within) + "; across the two intersections "
            + "; ".join(across) + ". It changes the top candidate's FDE by about a centimetre "
            "within a recording and helps where the patterns come from Changchun and predict "
            "Chongqing, but the mixture NLL rises on Changchun's windows (within the "
            "recording and as the target), where the patterns' other speed hedged a change "
            "of pace. Measured and left as an option.")

    def at_or_below_cvm(m: str) -> list[str]:
        """The recordings where ``m``'s top-candidate FDE is at or below CVM's."""
        return [CITY[rec] for rec in RECORDINGS
                if val(tabs.get(f"ablation_{rec}_sliding.json"), m, "fde_m")
                <= val(tabs.get(f"ablation_{rec}_sliding.json"), "CVM", "fde_m")]

    spread_keys = [("FDE", "fde_m", 4, " m"), ("NLL", "nll", 2, ""), ("ECE", "ece", 3, "")]
    spread_files = ([f"ablation_{rec}_sliding.json" for rec in RECORDINGS]
                    + [transfer_name(RECORDINGS[x], RECORDINGS[y]) for x, y in ((0, 1), (1, 0))])
    spread_names = ([CITY[rec] for rec in RECORDINGS]
                    + [f"{CITY[RECORDINGS[x]]} to {CITY[RECORDINGS[y]]}"
                       for x, y in ((0, 1), (1, 0))])

    def training_spread() -> list[str]:
        cvm = []
        for rec in RECORDINGS:
            t = tabs.get(f"ablation_{rec}_sliding.json")
            cvm.append(f"{CITY[rec]} {num(val(t, 'CVM', 'fde_m'), 4)} m, NLL "
                       f"{num(val(t, 'CVM', 'nll'), 2)}")
        m = "B-CASNSC-3 chord speed spread"
        within, across = beside_default(m, spread_keys)
        worse = [n for n, f in zip(spread_names[2:], spread_files[2:])
                 if val(tabs.get(f), m, "nll") > val(tabs.get(f), "CVM", "nll")]
        reading = (f"Across the intersections its NLL is above CVM's ({', '.join(worse)}): the "
                   "spread is the training intersection's, and another intersection's "
                   "pedestrians may keep their pace more or less. " if worse else "")
        return bullet(
            f"`{m}` (`rollout_speed=\"chord\", speed_spread=\"training\"`: the chord speed, "
            "and the pattern candidates' positional std adds in quadrature the "
            "constant-velocity model's along-track error per step on the training windows that "
            "do not stop, `bayes_casnsc/casnsc/fitting.py: fit_speed_spread`, so that a pattern "
            "that keeps CVM's speed also carries its speed error; tried because the chord "
            "speed's NLL rose where the patterns' other speed had hedged a change of pace): "
            "within a recording " + "; ".join(within) + " (CVM to four decimals: "
            + "; ".join(cvm) + "); across the two intersections " + "; ".join(across) + ". "
            + reading + "Measured and left as an option.")

    def observed_spread() -> list[str]:
        m = "B-CASNSC-3 chord speed observed spread"
        within, across = beside_default(m, spread_keys)
        d = {k: [val(tabs.get(f), m, k) - val(tabs.get(f), BASE, k)
                 for f in spread_files] for k in ("fde_m", "nll", "ece")}
        higher = max(d["fde_m"])
        tally = (f"Against the default its top-candidate FDE is lower in "
                 f"{sum(x < 0 for x in d['fde_m'])} of the four settings"
                 + (f" (at most {num(1e3 * higher, 1)} mm higher elsewhere)" if higher > 0
                    else "")
                 + f", its NLL lower in {sum(x < 0 for x in d['nll'])} and its ECE higher in "
                 f"{sum(x > 0 for x in d['ece'])}. ")
        below = at_or_below_cvm(m)
        if below:
            tally += (f"Within {' and '.join(below)} its top-candidate FDE is at or below "
                      "CVM's. ")
        return bullet(
            f"`{m}` (`rollout_speed=\"chord\", speed_spread=\"observed\"`: the speed error "
            "read from each observation instead, `t_h |s_mean - s_chord| / sqrt(2)` per axis, "
            "the distance by which its two speed estimates part, "
            "`bayes_casnsc/casnsc/rollout.py: observed_speed_spread`; nothing is learned from "
            "the training intersection's pace): within a recording " + "; ".join(within)
            + "; across the two intersections " + "; ".join(across) + ". " + tally
            + "Measured on these two recordings and left as an option: a default should be "
            "chosen by a rule on the training folds (as `prior_mean=\"auto\"` is; the next "
            "row).")

    def auto_speed() -> list[str]:
        m = "B-CASNSC-3 auto speed observed spread"
        within, across = beside_default(m, spread_keys)
        chord = "B-CASNSC-3 chord speed observed spread"
        chose = []
        for name, f in zip(spread_names, spread_files):
            t = tabs.get(f)
            fde = val(t, m, "fde_m")
            kind = ("the paper's mean speed everywhere" if abs(fde - val(t, BASE, "fde_m"))
                    < 1e-9 else "the chord speed everywhere"
                    if abs(fde - val(t, chord, "fde_m")) < 1e-9
                    else "neither (on some folds the speed, or through the NLL the prior "
                         "mean, was chosen otherwise)")
            chose.append(f"{name}: {kind}")
        below = at_or_below_cvm(m)
        synthetic = ""
        try:
            t = tabs.get("ablation_synthetic_decision.json")
            synthetic = (
                "On the synthetic intersection (decision protocol) "
                + versus(t, m, against="against the previous default's") + "; "
                f"a synthetic fold's mean fit took {num(mean_fit(t, m), 0)} s against "
                f"{num(mean_fit(t, BASE), 0)} s (separate runs; each speed re-predicts the "
                "held-out cases for both prior means and tempers them, and in this row the "
                "inner models still held tracks out again themselves, since fixed: the "
                f"default, which scores four pairs, took {num(mean_fit(t, 'B-CASNSC-3'), 0)} s). ")
        except Missing:
            pass
        return bullet(
            f"`{m}` (`rollout_speed=\"auto\", speed_spread=\"observed\"`: the observed spread, "
            "and the speed chosen between the paper's mean and the chord speed on the inner "
            "split's held-out cases by the prior mean's one-standard-error rule, each speed "
            "re-predicting the same inner models, `bayes_casnsc/casnsc/selection.py`): within "
            "a recording " + "; ".join(within) + "; across the two intersections "
            + "; ".join(across) + ". What the rule chose, read from the top candidates' FDE "
            "(equal to the previous default's, to the chord row's, or to neither): " + "; ".join(chose)
            + ". "
            + (f"Within {' and '.join(below)} its top-candidate FDE is at or below CVM's. "
               if below else "")
            + synthetic + "The rule reads the training tracks only. The default now chooses "
            "the spread with the speed, by the same rule (`B-CASNSC-3`).")

    def default_choice() -> list[str]:
        """The default (speed and spread chosen) against :data:`BASE` and CVM."""
        m = "B-CASNSC-3"
        within, across = beside_default(m, spread_keys)
        t = tabs.get("ablation_synthetic_decision.json")
        gap, kept = [], []
        for rec in RECORDINGS:
            r = tabs.get(f"ablation_{rec}_sliding.json")
            gap.append(f"{CITY[rec]} {num(1e3 * (val(r, m, 'fde_m') - val(r, 'CVM', 'fde_m')), 1)}"
                       " mm")
            if abs(val(r, m, "fde_m") - val(r, BASE, "fde_m")) < 1e-9:
                kept.append(CITY[rec])
        fde_vs_cvm = ("Its top candidate's FDE minus CVM's, within a recording: "
                      + ", ".join(gap) + (f" (in {' and '.join(kept)} it equals the paper's "
                                          "speed's: the rule kept that speed on every fold; "
                                          "it reads the held-out accuracy, then the NLL)"
                                          if kept else "") + ". ")
        lower = [n for n, f in zip(spread_names, spread_files)
                 if val(tabs.get(f), m, "nll") < val(tabs.get(f), BASE, "nll")]
        higher = [n for n in spread_names if n not in lower]
        nll_moves = ("Its NLL is lower than the previous default's in " + ", ".join(lower)
                     + (" and higher in " + ", ".join(higher)
                        + ": a choice made on one intersection's tracks need not carry to "
                        "another's" if higher else ""))
        return bullet(
            f"`{m}`, the default since the second change of 2026-12-17 (`rollout_speed=\"auto\"`, "
            "`speed_spread=\"auto\"`: the rollout speed and the speed spread chosen together "
            "among the four pairs of the paper's mean or the chord speed and no or the "
            "observed spread, on the inner split's held-out cases by the prior mean's rule), "
            f"against the previous default `{BASE}`: within a recording " + "; ".join(within)
            + "; across the two intersections " + "; ".join(across) + ". On the synthetic "
            "intersection " + versus(t, m) + "; a synthetic fold's mean fit took "
            f"{num(mean_fit(t, m), 0)} s against {num(mean_fit(t, BASE), 0)} s (separate runs). "
            + fde_vs_cvm + nll_moves + ".")

    def behaviours_first() -> list[str]:
        m = "B-CASNSC-3 behaviours first"
        across = across_default(m, [("FDE", "fde_m", 3, " m"), ("NLL", "nll", 2, ""),
                                    ("ECE", "ece", 3, "")])
        return bullet(
            f"`{m}` (`behaviour_labels=\"behaviours first\"`: a label window is labelled with "
            "its closest correct behaviour whenever one is correct, and `pattern` only where no "
            "behaviour is; tried because, with the constant-velocity prior mean, a pattern "
            "candidate and keeping on often both head the right way, and the closest rule then "
            "gives the weight to the pattern, rolled out at the mean observed speed instead of "
            "CVM's), "
            "across the two intersections: " + "; ".join(across) + ". The top candidate "
            "becomes keeping on and its FDE is CVM's, but the calibration breaks: the "
            "evaluation's correct candidate is the closest correct one, which on straight "
            "windows is often a pattern candidate a few centimetres nearer than keeping on, so "
            "a weight that follows this label is not the probability of being correct. The "
            "default keeps the evaluation's rule. Measured across the intersections only "
            "(`python experiments/transfer_sind.py`) and left as an option.")

    def agreement() -> list[str]:
        m = "B-CASNSC-3 pattern agreement"
        parts = against_default(m)
        return bullet(
            f"`{m}` (`behaviour_agreement=True`: the behaviour categorical also reads the "
            "share of the pattern candidates' weight that points where keeping on does, "
            "`bayes_casnsc/behaviours/features.py: pattern_agreement`, from the held-out "
            "models' candidates weighted as the model weights its own; tried because of "
            "[where the weight goes](#where-the-weight-goes) below): " + "; ".join(parts)
            + ". On SinD it changes next to nothing (there the pattern candidates alone "
            "score as keeping on does); on the synthetic intersection it costs accuracy, on "
            "the turning cases most. Measured and left off.")

    def merged() -> list[str]:
        m = "B-CASNSC-3 merged duplicates"
        parts = [f"{where} {row_figs(tabs.get(name), m, ece=True, paired=True)}, Brier "
                 f"{num(val(tabs.get(name), m, 'brier'), 3)} against "
                 f"{row_figs(tabs.get(name), 'B-CASNSC-3', ece=True, paired=True)}, Brier "
                 f"{num(val(tabs.get(name), 'B-CASNSC-3', 'brier'), 3)}"
                 for name, where in every_ablation]
        sind = every_ablation[:len(RECORDINGS)]

        def where_(test) -> list[str]:
            return [w for name, w in sind if test(tabs.get(name))]

        fde = where_(lambda t: val(t, m, "fde_m") <= val(t, "CVM", "fde_m"))
        ece = where_(lambda t: val(t, m, "ece") <= val(t, "CVM", "ece"))
        nll = where_(lambda t: val(t, m, "nll") > val(t, "CVM", "nll"))
        cvm = "; ".join(f"{w} FDE {num(val(tabs.get(n), 'CVM', 'fde_m'), 3)} m, NLL "
                        f"{num(val(tabs.get(n), 'CVM', 'nll'), 2)}, ECE "
                        f"{num(val(tabs.get(n), 'CVM', 'ece'), 3)}" for n, w in sind)
        reading = []
        if fde:
            reading.append(f"its top-candidate FDE is at or below CVM's in {' and '.join(fde)}")
        if ece:
            reading.append(f"its ECE at or below CVM's in {' and '.join(ece)}")
        if nll:
            reading.append(f"but its mixture NLL rises above CVM's in {' and '.join(nll)}")
        return bullet(
            f"`{m}` (`merge_duplicates=0.95`: in every prediction set the candidates that no "
            "step tells apart at the 95% level of a chi-square test on their positions become "
            "one, with their summed weight and their first two moments, "
            "`bayes_casnsc/reduction.py`; tried because keeping on and the patterns that "
            "revert to it split one hypothesis's weight, of which the evaluation credits the "
            "closest only): " + "; ".join(parts) + " (CVM: " + cvm + "). On SinD "
            + ", ".join(reading) + ". The duplicates were a scale mixture (a tight and a wide "
            "Gaussian about the same path) whose heavy tails carried the mixture's NLL; one "
            "Gaussian per group has lighter tails. Left as an option for users who want "
            "distinct hypotheses with calibrated weights; the default keeps the unmerged set.")

    out += (note(reading) + note(earlier) + note(motion_only) + note(corner_frame) + note(turns)
            + note(corner_context) + note(curb_transitions) + note(patterns_only)
            + note(five_folds)
            + note(chord_speed) + note(training_spread)
            + note(observed_spread) + note(auto_speed) + note(default_choice)
            + note(behaviours_first)
            + note(agreement) + note(merged) + note(synthetic) + [""])
    out += para(
        "Lab note (2026-12-16). With the constant-velocity prior mean fixed, B-CASNSC-3 lost its "
        "former lead over CVM on the synthetic decision protocol (the `CV mean` row: the keep "
        "category and the patterns' reversion to the observed heading take the weight that the "
        "patterns and their context gave the turns). `prior_mean=\"auto\"` now chooses the mean "
        "per training set on the inner split's held-out cases. On both SinD recordings the "
        "B-CASNSC-3 rows equal the `CV mean` rows, so every fold chose the constant-velocity "
        "mean (on the first fold of each, the zero mean was 24 and 21 points less accurate on "
        "the held-out cases, far beyond one standard error). On the two synthetic folds "
        "inspected, the held-out accuracies of the two were within one standard error (43 "
        "decision cases per inner split) and the zero mean had the lower NLL, which restores "
        "the turning predictions (turning windows 49% against CVM's 8%). "
        "The behaviours stay on: scoring them on the held-out tracks needs a behaviour "
        "categorical cross-fitted inside them, which made one synthetic fit five times slower, "
        "and on one fold of each data set measured that way their held-out NLL gain was large "
        "everywhere (synthetic 1.41 to 1.13, Chongqing 1.63 to 0.58). The choice costs one more "
        "inner fit: a Chongqing fold fits in 31.7 s instead of 20.3 s when run alone (the fit "
        "times in the tables above were taken with two folds fitting at once beside other "
        "jobs). Tried and left off (2026-12-16): the behaviour categorical reading the patterns' "
        "scores of each window (best source log likelihood per sample and support, "
        "`BehaviourModel(pattern_scores=True)`) changed nothing within a recording (Chongqing "
        "NLL 0.775 against 0.774, Changchun 1.387 against 1.386, synthetic ECE 0.028 against "
        "0.026) and made the transfers worse (Changchun to Chongqing FDE 2.31 m against 1.99 m, "
        "ECE 0.196 against 0.146; Chongqing to Changchun ECE 0.082 against 0.047): on another "
        "intersection the scores move out of the range they were learned on. Earlier "
        "measurements: adding the GP residuals to the rollout's own moving 0.5 s "
        "chord instead of the observed heading `d_0` gave 93.9% instead of 95.2% on Chongqing, "
        "so the rollout keeps `d_0`.")
    out += behaviour_weights_section(inp.get("behaviour_weights"))
    out += sharpness_section(inp.get("sharpness"))
    return out


def sharpness_section(fig: dict | None) -> list[str]:
    """``figures/sharpness.json``: the synthetic scores with the pattern weights sharpened."""
    out = figure_head(
        "Accuracy against the sharpness of the weights", fig, "sharpness.json",
        "`python experiments/sharpness.py`: B-CASNSC-3 (defaults) on the synthetic Table I "
        "folds; the pattern candidates' weights of every prediction set raised to a power "
        "`gamma` inside the patterns' share and renormalised (`gamma = 1` is the model; the "
        "behaviours' weights unchanged), and the same cases scored again. An analysis of the "
        "test folds: nothing is chosen from it.")
    if fig is None:
        return out
    strata = sorted({k for r in fig["rows"] for k in r["strata"]})
    header = (["gamma", "accuracy (%)"] + [f"{k} (%)" for k in strata]
              + ["Brier", "ECE", "NLL"])
    body = [[num(r["gamma"], 2), num(r["accuracy_pct"], 1)]
            + [num(r["strata"][k], 1) for k in strata]
            + [num(r["brier"], 3), num(r["ece"], 3), num(r["nll"], 3)] for r in fig["rows"]]
    out += md_table(header, body) + [""]

    def reading() -> list[str]:
        rows = sorted(fig["rows"], key=lambda r: r["gamma"])
        one = next(r for r in rows if r["gamma"] == 1.0)
        best_brier = min(rows, key=lambda r: r["brier"])
        best_nll = min(rows, key=lambda r: r["nll"])
        reach = [r for r in rows if r["gamma"] > 1.0 and r["accuracy_pct"] >= 63.9]
        acc = [r["accuracy_pct"] for r in rows]
        rises = ("at every step of the grid" if all(a < b for a, b in zip(acc, acc[1:]))
                 else "over the grid, not at every step")
        lines = bullet(
            f"The accuracy rises with the power {rises}, from "
            f"{num(one['accuracy_pct'], 1)}% at the model's weights to "
            f"{num(rows[-1]['accuracy_pct'], 1)}% at `gamma = {num(rows[-1]['gamma'], 2)}`: it "
            "is linear in the weights, so it rewards weight on the most likely direction "
            "whatever its probability. The proper scores do not: the Brier score is lowest at "
            f"`gamma = {num(best_brier['gamma'], 2)}` and the mixture NLL at `gamma = "
            f"{num(best_nll['gamma'], 2)}`, and the ECE goes from {num(one['ece'], 3)} at the "
            f"model's weights to {num(rows[-1]['ece'], 3)}.")
        if reach:
            r = reach[0]
            lines += bullet(
                f"The earlier defaults' 63.9% (ECE 0.041) is reached at `gamma = "
                f"{num(r['gamma'], 2)}` ({num(r['accuracy_pct'], 1)}%, ECE {num(r['ece'], 3)}, "
                f"Brier {num(r['brier'], 3)} against {num(one['brier'], 3)}): a gap of that "
                "size in the synthetic accuracy is what a slightly sharper set of weights "
                "makes, at a worse Brier score. The model's tempering chooses its likelihood "
                "power by the Brier score of held-out training tracks, which does not pay for "
                "sharpness; a setting read off this table would be tuned on the test folds.")
        return lines
    return out + note(reading) + [""]


def behaviour_weights_section(fig: dict | None) -> list[str]:
    """``figures/behaviour_weights.json``: B-CASNSC-3's weight by kind of candidate and
    stratum."""
    out = figure_head(
        "Where the weight goes", fig, "behaviour_weights.json",
        "`python experiments/behaviour_weights.py`: B-CASNSC-3 (defaults) on the Table I "
        "folds, each prediction set's weight split by what proposed the candidate (keep, "
        "wait, the motion patterns): the mean weight of each kind and its part of the set's "
        "accuracy (the weight of its candidates within 40 degrees of the true end point; the "
        "parts sum to the accuracy), beside the accuracy of the pattern candidates alone "
        "(their weights renormalised) and of the keep candidate alone (constant velocity).")
    if fig is None:
        return out
    header = ["data", "stratum", "cases (tracks)", "weight keep / wait / patterns",
              "accuracy (%)", "of it: keep / wait / patterns", "patterns alone (%)",
              "keep alone (%)"]
    body = []
    for ds in fig["datasets"]:
        for stratum, st in ds["strata"].items():
            acc = st["keep_accuracy"] + st["wait_accuracy"] + st["patterns_accuracy"]
            body.append([f"`{ds['name']}` ({ds['protocol']})", stratum,
                         f"{st['cases']} ({st['tracks']})",
                         " / ".join(num(st[f"{k}_weight"], 3)
                                    for k in ("keep", "wait", "patterns")),
                         num(acc, 1),
                         " / ".join(num(st[f"{k}_accuracy"], 1)
                                    for k in ("keep", "wait", "patterns")),
                         num(st["patterns_only"], 1), num(st["keep_only"], 1)])
    out += md_table(header, body) + [""]

    def reading() -> list[str]:
        by = strata_of(fig)
        syn = by["synthetic"]
        acc = {k: syn[k]["keep_accuracy"] + syn[k]["wait_accuracy"]
               + syn[k]["patterns_accuracy"] for k in ("all", "straight", "turning")}
        lines = bullet(
            "On the synthetic decision cases the behaviour categorical barely tells the strata "
            f"apart: keep takes {num(syn['straight']['keep_weight'], 3)} of the weight where "
            f"the pedestrian walks on and {num(syn['turning']['keep_weight'], 3)} where they "
            "turn. It gains where they walk on (the set's accuracy "
            f"{num(acc['straight'], 1)}% against {num(syn['straight']['patterns_only'], 1)}% "
            "for the pattern candidates alone) and loses more where they turn "
            f"({num(acc['turning'], 1)}% against {num(syn['turning']['patterns_only'], 1)}%): "
            f"{num(acc['all'], 1)}% against {num(syn['all']['patterns_only'], 1)}% over all "
            "cases. Its features (the observed motion, the "
            "corner's signals and curb distances) do not say which way a pedestrian entering "
            "a corner will go; the patterns' transition model and GP likelihood do, and keep "
            "dilutes them.")
        sind = [(n, label) for n, label in (("sind:6_22_NR_1", "Chongqing"),
                                             ("sind:changchun_pudong_507_009", "Changchun"))
                if n in by]
        if not sind:
            return lines
        for name, label in sind:
            t = by[name]
            lines += bullet(
                f"{label}: keep takes {num(t['straight']['keep_weight'], 3)} of the weight on "
                f"straight windows and {num(t['turning']['keep_weight'], 3)} on turning ones; "
                f"the patterns alone reach {num(t['all']['patterns_only'], 1)}% "
                f"(turning {num(t['turning']['patterns_only'], 1)}%) against keep alone's "
                f"{num(t['all']['keep_only'], 1)}% ({num(t['turning']['keep_only'], 1)}%).")
        lines += bullet(
            "On SinD the pattern candidates alone already reach the set's accuracy: with the "
            "constant-velocity prior mean they keep on where their data end. There the "
            "behaviours change the mixture's NLL and "
            "calibration, not its accuracy (the ablation's `-behaviours` rows above: the same "
            "accuracy, a much higher NLL).")
        return lines

    out += note(reading) + [""]
    return out


BENCH_DESCRIPTIONS = {
    "quick": "smoke-size run",
    "seed": "seed of the synthetic inputs",
    "device": "torch device",
    "dtype": "floating-point type",
    "threads": "torch threads",
    "torch": "torch version",
    "python": "Python version",
    "machine": "machine",
    "processor": "processor",
    "n_train": "training tracks of the default model",
    "fit_s": "fit time of each feature set on the training tracks (s)",
    "bank_build_s": "building the stacked GP bank (s)",
    "n_gp_patterns": "GP motion patterns of the CASNSC-3 model",
    "max_points_per_gp": "points per GP (cap)",
    "predict_single_ms": "one `predict` call (ms)",
    "predict_batch_ms_per_ped": "`predict_batch`, per pedestrian, by batch size (ms)",
    "predict_batch_stages_ms_per_ped": "stages of the largest batch, per pedestrian (ms)",
    "predict_batch_ms_per_ped_float32": "`predict_batch` in float32, per pedestrian (ms)",
    "gpytorch_loop_ms": "the same prediction through the stock gpytorch models, one loop (ms)",
    "speedup_vs_gpytorch_loop": "gpytorch loop / `predict`",
    "speedup_vs_gpytorch_loop_batched": "gpytorch loop / `predict_batch` per pedestrian",
    "max_abs_diff_vs_gpytorch_m": "largest difference of the fast path from gpytorch (m)",
    "fit_s_scaling": "CASNSC-3 fit time on 1x, 4x, 16x the tracks (s)",
    "fit_s_scaling_tracks": "tracks of each scaling fit",
    "fit_s_scaling_ratio": "fit time at 16x / at 1x",
    "peak_rss_mb": "peak resident memory (MB)",
    "reproduce_quick_s": "a small quick cross-validation, the same run serially (`jobs1`) "
                         "and with 2 worker processes (`jobs2`; wall s); `speedup` = "
                         "`jobs1 / jobs2`",
    "predict_single_ms_fast": "one `predict` call with fast variances (ms)",
    "predict_batch_ms_per_ped_fast": "`predict_batch` with fast variances, per pedestrian (ms)",
    "predict_batch_stages_ms_per_ped_fast": "stages of the largest batch with fast variances, "
                                            "per pedestrian (ms)",
    "fast_var_max_path_err_m": "fast against exact variances at the default rank: largest path "
                               "difference (m)",
    "fast_var_max_weight_err": "fast against exact variances at the default rank: largest "
                               "weight difference",
    "rollout_numpy_max_rows": "rows up to which a CPU rollout runs on numpy",
}

#: Bench keys with a table of their own (not in the key/value table).
BENCH_OWN_TABLES = ("fast_variance", "rollout_engine_ms", "predict_single_stages_ms")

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


def _sub_key(s: str) -> tuple:
    """Sub-keys in numeric order where they start with a number (1, 64, 1024; 1x, 4x, 16x)."""
    m = re.match(r"\d+", s)
    return (0, int(m.group()), s) if m else (1, 0, s)


def bench_value(v: Any) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return f"{v:.4g}"
    if v is None:
        return "–"
    return f"`{v}`"


def fast_variance_table(fv: Any) -> list[str]:
    """The fast-variance figures of the bench, one row per rank of the low-rank cache."""
    if not isinstance(fv, dict) or not isinstance(fv.get("ranks"), dict):
        return []
    out = para(
        f"Fast predictive variances (`GPBank(variance=\"fast\")`, scheme `{fv['scheme']}`) "
        f"against the exact ones on {fv['n_windows']} sliding windows of the bench model, per "
        f"rank of the low-rank cache; the source stage is timed on a batch of {fv['batch']} "
        f"({num(fv['source_ms_per_ped_exact'], 3)} ms per pedestrian exact). Paths differ only "
        "where the source atom or the candidates changed.")
    body = []
    for r in sorted(fv["ranks"], key=_sub_key):
        f = fv["ranks"][r]
        body.append([r, f"{f['var_rel_max']:.2g}", f"{f['path_max_m']:.3g}",
                     f"{f['weight_max']:.2g}", f"{f['nll_mean_diff']:+.2g}",
                     str(f["source_changes"]), num(f["source_ms_per_ped"], 3),
                     num(f["speedup_source"], 2)])
    out += md_table(["rank", "max rel. variance error", "max path diff (m)", "max weight diff",
                     "mean NLL diff", "windows with another source", "source ms / ped",
                     "source speedup"], body) + [""]
    return out


#: The stages of ``predict_batch``'s ``timing``, in order, with their meaning.
SINGLE_STAGES = (
    ("observed_s", "observation windows, velocities and features"),
    ("source_s", "source likelihoods: every observed sample under every unitary pattern"),
    ("candidates_s", "candidate rows, their prior and their likelihoods"),
    ("rollout_s", "feature program, the H rollout steps and the variances along them"),
    ("behaviours_s", "the behaviour candidates (B-CASNSC only)"),
    ("total_s", "the whole call"),
)


def latency_tables(bench: dict) -> list[str]:
    """"Single-prediction latency": the stage profile of one prediction and the rollout's
    numpy and torch engines by number of rows."""
    stages, engine = bench.get("predict_single_stages_ms"), bench.get("rollout_engine_ms")
    if not isinstance(stages, dict) and not isinstance(engine, dict):
        return []
    out = ["### Single-prediction latency", ""]
    if isinstance(stages, dict):
        out += para(
            "The stages of one prediction (median over the bench's single decision windows, "
            f"`predict_single_stages_ms`; the whole `predict` call took "
            f"{num(bench['predict_single_ms'], 2)} ms).")
        out += md_table(["stage", "ms", "what it does"],
                        [[f"`{k}`", num(stages[k], 2), text] for k, text in SINGLE_STAGES
                         if _is_num(stages.get(k))]) + [""]
    if isinstance(engine, dict):
        body = []
        for r in sorted(engine, key=_sub_key):
            f = engine[r]
            body.append([r, num(f["numpy"], 2), num(f["torch"], 2),
                         num(f["torch"] / f["numpy"], 2)])
        cut = bench.get("rollout_numpy_max_rows")
        faster = [int(r) for r in engine if engine[r]["numpy"] < engine[r]["torch"]]
        out += para(
            "The rollout loop is one array-generic code (`bayes_casnsc/arrays.py`) run on numpy "
            "or on torch. A step is some 25 small array operations; numpy's cost per operation "
            "is a fraction of torch's eager dispatch, while torch runs the arithmetic of many "
            "rows on two threads. `rollout_engine_ms` times the rollout stage alone on both, "
            "for the same rows (entries of four rows of the bench model). A CPU rollout runs "
            f"on numpy up to {cut} rows (`NUMPY_MAX_ROWS`, a constant set from this "
            "measurement)" + (f"; in this run numpy was the faster up to {max(faster)} rows."
                              if faster else "; in this run torch was the faster throughout."))
        out += md_table(["rows", "numpy ms", "torch ms", "torch / numpy"], body) + [""]
    if isinstance(stages, dict) and all(_is_num(stages.get(k)) for k in
                                        ("source_s", "rollout_s", "total_s")):
        out += para(
            "What bounds a single prediction: the source stage is one product per unitary "
            "pattern of its observed samples' kernel row with `[alpha, L^-T]` (the exact "
            f"predictive variances, `O(N^2)` per sample with `N = {bench['max_points_per_gp']}`"
            "), near this CPU's arithmetic limit; the rollout is H sequential steps whose "
            "cost is the number of array operations, not their arithmetic; the rest is the "
            "orchestration of a batch of one (observation, candidate rows, assembly). With "
            f"the source at {num(stages['source_s'], 2)} ms and the rollout at "
            f"{num(stages['rollout_s'], 2)} ms of {num(stages['total_s'], 2)} ms"
            + (", the 5 ms target would need the rollout's steps compiled into one kernel (a "
               "compiled unrolled loop, below, or a hand-written native one) as well as less "
               "orchestration." if stages["total_s"] > 5.0 else "."))
    return out


def compile_table(fig: Any, single_ms: Any = None) -> list[str]:
    """``figures/compile_rollout.json``: torch.compile of the rollout of one pedestrian."""
    if not isinstance(fig, dict) or "eager" not in fig:
        return []
    out = para(
        f"torch.compile of the rollout on CPU (`python experiments/compile_rollout.py`, "
        f"[`compile_rollout.json`]({FIGURES_LINK}/compile_rollout.json)): the rollout of "
        f"one pedestrian's candidates, H = {fig['H']} steps, {fig['n_windows']} decision "
        f"windows of the bench model, torch {fig['torch']}, {fig['threads']} threads, backend "
        f"`{fig.get('backend', 'inductor')}`. Compile time is cold (an empty inductor cache) and "
        "includes the recompilation on a later window's shapes."
        + (" The file predates the rollout's numpy engine: its `eager` row is the torch "
           "engine, and each compiled variant traces the torch code." if "engine" not in fig
           else f" Its `eager` row is the {fig['engine']} engine."))
    body = []
    for name in ("eager", "compiled_function", "compiled_step", "compiled_loop"):
        f = fig.get(name)
        if not isinstance(f, dict):
            continue
        be = f.get("break_even_predictions")
        body.append([f"`{name}`", num(f["compile_s"], 1), num(f["steady_ms"], 2),
                     num(f["speedup"], 2), "–" if be is None else str(be),
                     f"{f['max_abs_diff_m']:.1g}"])
    out += md_table(["variant", "compile s", "steady ms", "speedup", "break-even predictions",
                     "max diff (m)"], body) + [""]
    loop, step = fig.get("compiled_loop"), fig.get("compiled_step")
    if isinstance(loop, dict) and isinstance(step, dict):
        share = ""
        if _is_num(single_ms):
            share = (f"The eager rollout of one pedestrian takes "
                     f"{num(fig['eager']['steady_ms'], 1)} ms of the bench's "
                     f"{num(single_ms, 1)} ms single prediction. ")
        out += para(
            share + "Compiling the step function alone does not win: each of the 50 calls pays the "
            "compiled graph's guards and dispatch, about what the eager operations cost. "
            "Compiling `rollout_entries` as it stands is slower still: the entry slicing builds "
            "a `GPEntries` per chunk (a graph break). Only the 50 steps unrolled in one graph "
            f"win, {num(loop['speedup'], 1)}x at steady state, after {num(loop['compile_s'], 0)} "
            f"s of compiling: they repay it after {loop['break_even_predictions']} single "
            "predictions. The estimator therefore does not compile (nothing requires a "
            "compiler); a long-running service predicting one pedestrian at a time is where "
            "the unrolled loop would pay, and it needs the feature programs' tables passed as "
            "tensors (a program is a closure rebuilt for every prediction's signal times).")
    return out


def sec_bench(inp: dict) -> list[str]:
    out = ["## Speed benchmark", ""]
    bench = inp["bench"]
    out += para(
        "`bayes-casnsc bench --json bench.json`: fixed seeded synthetic inputs, the default "
        "CASNSC-3 model; prediction times are medians of repeated calls. Source: "
        f"[`bench.json`]({RESULTS_LINK}/bench.json).")
    if bench is None:
        return out + para("`results/bench.json` is missing; run the command above.")
    body = []
    for key in sorted(bench):
        if key in BENCH_OWN_TABLES:
            continue  # their own tables below
        v = bench[key]
        desc = BENCH_DESCRIPTIONS.get(key, "")
        if isinstance(v, dict):
            subs = sorted(v, key=_sub_key)
            for sub in subs:
                body.append([f"`{key}.{sub}`", bench_value(v[sub]), desc])
        else:
            body.append([f"`{key}`", bench_value(v), desc])
    out += md_table(["key", "value", "meaning"], body) + [""]
    targets = []
    for key, sub, op, target, text in BENCH_TARGETS:
        v = bench.get(key)
        if sub is not None:
            v = v.get(sub) if isinstance(v, dict) else None
        if not _is_num(v):
            continue
        ok = {"<=": v <= target, "<": v < target, ">=": v >= target}[op]
        label = f"`{key}`" + (f" at `{sub}`" if sub else "")
        targets.append([label, bench_value(float(v)), text, "met" if ok else "**not met**"])
    if targets:
        out += [f"Against the speed targets ({bench.get('threads', '?')} threads, "
                f"`{bench.get('device', '?')}`, `{bench.get('dtype', '?')}`):", ""]
        out += md_table(["measure", "measured", "target", ""], targets) + [""]

    out += fast_variance_table(bench.get("fast_variance"))
    out += latency_tables(bench)
    out += compile_table(inp.get("compile"), bench.get("predict_single_ms"))

    def reading() -> list[str]:
        st = bench["predict_batch_stages_ms_per_ped"]
        f32 = bench.get("predict_batch_ms_per_ped_float32", {}).get("1024")
        text = (
            "What dominates (the stage profile of the 1024 batch): the exact predictive "
            "variances. Algorithm 1 evaluates every observed sample under every unitary "
            "pattern to find the source atom, and every rollout step of every candidate; each "
            "predictive variance costs `O(N^2)` with up to "
            f"`N = {bench['max_points_per_gp']}` points per GP. They run as large matrix "
            "products near the CPU's limit: the source stage takes "
            f"{num(st['source_s'], 2)} ms, the rollout {num(st['rollout_s'], 2)} ms and the "
            f"candidate likelihoods {num(st['candidates_s'], 2)} ms per pedestrian. Reaching "
            "0.1 ms per pedestrian would need a GPU (`predict_batch(..., device=\"cuda\")`; not "
            f"measured here, the benchmark ran on `{bench['device']}`) or a cheaper variance "
            "(inducing-point or low-rank GPs with a few dozen points: a change of the model, "
            "not of the implementation; an exact low-rank truncation with a 1e-4 error bound "
            "only halved the cost). A single prediction is bounded differently (see "
            "\"Single-prediction latency\" above).")
        if _is_num(f32):
            text += (f" float32 is no faster on this CPU ({num(f32, 1)} ms per pedestrian at "
                     "1024).")
        text += (" The fast path agrees with the stock gpytorch models to "
                 f"{bench['max_abs_diff_vs_gpytorch_m']:.1g} m.")
        return para(text)

    try:
        out += reading()
    except (KeyError, TypeError, AttributeError):
        pass
    out += fit_note(inp)
    return out


def fit_note(inp: dict) -> list[str]:
    """Lab note on the fit time (2026-12-17), the Table I wall time read from its file."""
    t1 = inp["tables"].get("synthetic_table1.json") or {}
    text = (
        "Fit time (lab note, 2026-12-17). A GP fit's Adam steps take the marginal likelihood's "
        "gradient in closed form (`bayes_casnsc/patterns/mll.py`, Rasmussen & Williams eq. "
        "5.9: one Cholesky factor and one inverse per step) instead of autograd through "
        "gpytorch's `ExactMarginalLogLikelihood` and the Cholesky factor: the same gradient "
        "and the same fitted hyper-parameters to rounding (`tests/patterns/test_mll.py`; "
        "`GPConfig(gradient=\"autograd\")` keeps the stock path). Pyro checks the "
        "arguments of the first SVI step only (the same draws, bit for bit: "
        "`tests/test_transition_model.py`), and the parallel cross-validation sends back "
        "only the first fold's fitted models (a fitted CASNSC-3 pickles to about 160 MB).")
    text += (" The synthetic Table I with `--jobs 2` took 1097 s before these changes (the "
             "file as of commit b826d83) and "
             f"{num(SVI_BEFORE['wall_time_s'], 0)} s after them and the later changes of "
             "B-CASNSC-3's defaults (the file as of commit 13de967; every row but B-CASNSC-3 "
             "the same to 4e-12 relative).")
    return para(text) + svi_note(t1)


#: The synthetic Table I before the transition model's SVI steps ran in torch (the file as
#: of commit 13de967): wall time with ``--jobs 2`` and the mean fit per fold of the rows
#: that fit Bayesian categoricals.
SVI_BEFORE = {"wall_time_s": 683.5, "B-CASNSC-3": 120.5, "ASNSC-CV": 60.9}


def svi_note(t1: dict) -> list[str]:
    """Lab note on the transition model's SVI engine (2026-12-17): :data:`SVI_BEFORE`
    against :data:`SVI_AFTER`, then the note on the behaviour labels with the Table I file's
    figures."""
    text = (
        "Transition fits (lab note, 2026-12-17). The Bayesian categoricals (the transition "
        "model and the behaviour categorical, whose context choice alone cross-fits it ten "
        "times) ran 1000 Pyro `SVI.step` calls per fit, and most of a step was Pyro tracing "
        "the model and the guide, not arithmetic. With the normal guide the steps after the "
        "first and the draws from the guide now run in plain torch "
        "(`TransitionModelConfig(svi_engine=\"auto\")`, `bayes_casnsc/transitions/"
        "inference.py`): the same estimator, the same random stream and Pyro's own ClippedAdam "
        "states, so the draws are those of `SVI.step` and `Predictive` (bit-identical on "
        "this machine; `tests/test_transition_model.py` holds them to 1e-10; "
        "`svi_engine=\"pyro\"` keeps the stock path). A B-CASNSC-3 fit on the 218 "
        "synthetic training tracks went from 105 s to 88 s in one process, with the same "
        "predictions to the bit. On the synthetic Table I with `--jobs 2` (every figure but "
        "the times the same as before): wall time "
        f"{num(SVI_BEFORE['wall_time_s'], 0)} s before, {num(SVI_AFTER['wall_time_s'], 0)} s "
        "after (the file as of commit c37bb7e); mean fit per fold of B-CASNSC-3 "
        f"{num(SVI_BEFORE['B-CASNSC-3'], 1)} s before, {num(SVI_AFTER['B-CASNSC-3'], 1)} s "
        f"after, of ASNSC-CV {num(SVI_BEFORE['ASNSC-CV'], 1)} s before, "
        f"{num(SVI_AFTER['ASNSC-CV'], 1)} s after.")
    return [""] + para(text) + labels_note(t1)


#: The same figures after the SVI engine (the file as of commit c37bb7e).
SVI_AFTER = {"wall_time_s": 623.9, "B-CASNSC-3": 99.1, "ASNSC-CV": 53.5, "ASNSC": 21.0,
             "CASNSC-3": 21.5}


def labels_note(t1: dict) -> list[str]:
    """Lab note on the behaviour labels' work (2026-12-17), with the Table I file's figures
    against :data:`SVI_AFTER`."""
    text = (
        "Behaviour labels (lab note, 2026-12-17). The behaviour categorical's labels compare "
        "the behaviours' rollouts on the training windows (some 12400 in a synthetic fit) "
        "and, on the windows of the held-out tracks, the pattern candidates of the models "
        "that did not see them. The labels read paths only, and the fit computed more: the "
        "held-out models now roll their "
        "pattern candidates out without the candidates' likelihoods, priors and rollout "
        "variances (`CASNSC._pattern_paths`, `rollout_entries(variances=False)`; the same "
        "paths as `predict_batch`, tested bit for bit), `correct_candidate` computes the MHD "
        "only where two or more candidates pass the angle gate, and the MHD of a batch runs "
        "in blocks of 2^18 point pairs (in one block it was memory-bound: 5.8 s against "
        "0.78 s on 12426 windows of two candidates). The labels, the fitted models and the "
        "predictions are the same bit for bit. In one process a B-CASNSC-3 fit on the 218 "
        "synthetic training tracks went from 96.7 s to 87.7 s with the first two changes.")
    try:
        after = {"wall_time_s": float(t1["wall_time_s"]),
                 **{m: mean_fit(t1, m) for m in SVI_AFTER if m != "wall_time_s"}}
    except (KeyError, TypeError, Missing):
        return [""] + para(text)
    text += (" On the synthetic Table I with `--jobs 2` (`synthetic_table1.json`, every "
             "figure but the times the same as before): wall time "
             f"{num(SVI_AFTER['wall_time_s'], 0)} s before, {num(after['wall_time_s'], 0)} s "
             "after; mean fit per fold of B-CASNSC-3 "
             f"{num(SVI_AFTER['B-CASNSC-3'], 1)} s before, {num(after['B-CASNSC-3'], 1)} s "
             f"after, of ASNSC-CV {num(SVI_AFTER['ASNSC-CV'], 1)} s before, "
             f"{num(after['ASNSC-CV'], 1)} s after; the rows that fit no categorical took "
             f"ASNSC {num(after['ASNSC'], 1)} s (was {num(SVI_AFTER['ASNSC'], 1)} s) and "
             f"CASNSC-3 {num(after['CASNSC-3'], 1)} s (was {num(SVI_AFTER['CASNSC-3'], 1)} s) "
             "per fold in the same run.")
    if after["wall_time_s"] > 600:
        text += " That is above the 10-minute target."
    return [""] + para(text)


def sec_others(inp: dict) -> list[str]:
    known = set(COMMANDS) | {"transfer_synthetic.json"}
    others = [n for n in sorted(inp["tables"]) if n not in known]
    if not others:
        return []
    out = ["## Other result files", ""]
    for name in others:
        out += [f"### `{name}`", ""] + full_tables(inp["tables"][name], name, METRICS) + [""]
    return out


def render(inp: dict) -> str:
    parts: list[str] = []
    for sec in (sec_intro(), sec_files(inp), sec_overview(inp), sec_metrics(),
                sec_synthetic(inp), sec_calibration(inp), sec_transition(inp),
                sec_marginal(inp), sec_ard(), sec_transfer_synthetic(inp), sec_sind(inp),
                sec_sind_transfer(inp), sec_pooled(inp), sec_prior_mean(inp), sec_ablation(inp),
                sec_bench(inp),
                sec_others(inp)):
        parts += sec
    text = "\n".join(parts)
    text = re.sub(r"\n{3,}", "\n\n", text).rstrip("\n") + "\n"
    return text


def headline_table(results: Path = DEFAULT_RESULTS) -> str:
    """The top-level README's headline table (synthetic Table I, main rows), from the JSON."""
    data = check_table(results / "synthetic_table1.json",
                       _read_json(results / "synthetic_table1.json"))
    cols = [("accuracy_pct", "Accuracy (%)", 1), ("fde_m", "FDE (m)", 2), ("nll", "NLL", 2),
            ("ece", "ECE", 3)]
    rows = [r for r in data["rows"]
            if r["method"] in ("CVM", "Oracle", "ASNSC", "CASNSC-3", "B-CASNSC-3")]
    body = [[r["method"]] + [cell(r, k, nd) for k, _, nd in cols] for r in rows]
    return "\n".join(md_table(["Method"] + [h for _, h, _ in cols], body)) + "\n"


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
            for i, line in enumerate(diff):
                if i >= 40:
                    print("...", file=sys.stderr)
                    break
                print(line, file=sys.stderr)
            return 1
        return 0
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(text)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
