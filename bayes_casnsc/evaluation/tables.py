"""Result tables: summaries of per-case records and their Markdown rendering.

A summary row of one method holds, per metric of
:data:`~bayes_casnsc.evaluation.scoring.METRIC_KEYS`, the mean over the test cases and a 95%
percentile-bootstrap interval over cases (``ci95``); the expected calibration error
(``ece``) of the pooled ``(weight, hit)`` pairs of all cases, with a case bootstrap; the
number of cases and the mean fit time. :func:`results_table` is the JSON document of a
comparison: one row per method, with the rows per stratum under ``strata``, and for every
method but the reference (``CVM``) its paired difference against the reference on the same
cases (``paired``: :data:`PAIRED_KEYS`, track-clustered bootstrap interval,
:func:`~bayes_casnsc.evaluation.metrics.paired_difference`), and against the training data's
class frequencies (``Base rates``, :data:`BASE_RATES`) in ``paired_base_rates``, of the same
shape. The intent's top-class ECE (``intent_ece``) pools the cases' ``(probability, hit)``
pairs as ``ece`` does, ``intent_reliability`` holds its reliability diagram's bins,
``intent_mean_proba`` the mean predicted probability of each class beside the classes'
``intent_frequency`` among the true futures, and
``coverage_curve`` is the mean coverage of each level per step.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from . import metrics as M
from .scoring import METRIC_KEYS

__all__ = ["PAIRED_KEYS", "REFERENCE", "BASE_RATES", "paired_summary", "method_records", "pooled_ece", "summarize_records", "reliability_pairs",
           "results_table", "table_markdown"]

#: The metrics whose paired difference against the reference a table reports.
PAIRED_KEYS = ("accuracy_pct", "fde_m", "ade_m", "nll", "brier", "intent_log_score",
               "intent_brier", "energy_score")
#: The reference row of the paired differences.
REFERENCE = "CVM"
#: The second reference: the training folds' intent class frequencies.
BASE_RATES = "Base rates"

#: Bootstrap resamples of the ECE (each pools every case's pairs, so fewer than the means).
_ECE_BOOT_MAX = 500


def method_records(records: Sequence[dict], method: str,
                   stratum: str | None = None) -> list[dict]:
    """The records of one method (and one stratum, unless None)."""
    return [r for r in records if r["method"] == method
            and (stratum is None or r["stratum"] == stratum)]


def pooled_ece(pairs: Sequence[Sequence[tuple[float, bool]]], n_boot: int = 2000,
               seed: int | None = 0) -> tuple[float, list[float]]:
    """ECE over the pooled ``(weight, hit)`` pairs of all cases and its 95% case bootstrap.

    ``pairs[i]`` holds the pairs of case ``i``; the bootstrap resamples cases (at most 500
    resamples) and pools the pairs of the drawn cases.
    """
    conf = [np.array([w for w, _ in p]) for p in pairs]
    hit = [np.array([h for _, h in p], dtype=float) for p in pairs]
    ece = M.expected_calibration_error(np.concatenate(conf), np.concatenate(hit))
    rng = np.random.default_rng(seed)
    boots = []
    for _ in range(min(n_boot, _ECE_BOOT_MAX)):
        idx = rng.integers(0, len(pairs), len(pairs))
        boots.append(M.expected_calibration_error(np.concatenate([conf[i] for i in idx]),
                                                  np.concatenate([hit[i] for i in idx])))
    return float(ece), [float(np.percentile(boots, 2.5)), float(np.percentile(boots, 97.5))]


def summarize_records(records: Sequence[dict], method: str, stratum: str | None = None,
                      n_boot: int = 2000, seed: int | None = 0,
                      fit_times: Sequence[float] = ()) -> dict[str, Any]:
    """The summary row of one method over its records (see the module docstring).

    Metrics that some records lack are None, as is ``ece`` when a case has no candidate pairs;
    ``fit_time_s`` is the mean of ``fit_times`` (None when empty).
    """
    rows = method_records(records, method, stratum)
    out: dict[str, Any] = {"method": method, "n_cases": len(rows)}
    ci = {}
    for key in METRIC_KEYS:
        vals = np.array([r[key] for r in rows if r.get(key) is not None], dtype=np.float64)
        if vals.size == 0 or vals.size < len(rows):  # a metric some records do not have
            out[key] = None
            continue
        s = M.summarize(vals, n_boot=n_boot, seed=seed)
        out[key] = s["mean"]
        ci[key] = s["ci95"]
    for key, name in (("calib", "ece"), ("calib_merged", "ece_merged"),
                      ("intent_calib", "intent_ece")):
        pairs = [r.get(key, []) for r in rows]
        if rows and all(pairs):
            out[name], ci[name] = pooled_ece(pairs, n_boot, seed)
        else:
            out[name] = None
    if rows and all("intent_proba" in r for r in rows):
        out["intent_reliability"] = _reliability(rows)
        # the mean predicted probability of each class beside its frequency among the truths
        out["intent_mean_proba"] = np.mean([r["intent_proba"] for r in rows], axis=0).tolist()
        out["intent_frequency"] = (np.bincount([r["intent_true"] for r in rows], minlength=4)
                                   / len(rows)).tolist()
    curves = [r["coverage_curve"] for r in rows if r.get("coverage_curve")]
    if curves and all(c["t_s"] == curves[0]["t_s"] for c in curves):
        out["coverage_curve"] = {k: (curves[0][k] if k == "t_s" else
                                     np.mean([c[k] for c in curves], axis=0).tolist())
                                 for k in curves[0]}
    out["ci95"] = ci
    out["fit_time_s"] = float(np.mean(fit_times)) if len(fit_times) else None
    return out


def _reliability(rows: Sequence[dict], n_bins: int = 10) -> dict[str, list]:
    """The intent's reliability-diagram bins over the records ``rows``
    (:func:`~bayes_casnsc.evaluation.intent.intent_reliability` of the top class): per bin the
    mean confidence, the accuracy and the count (empty bins: NaN written as None)."""
    from .intent import intent_reliability

    bins = intent_reliability(np.array([r["intent_proba"] for r in rows]),
                              np.array([r["intent_true"] for r in rows]), n_bins)
    return {k: [None if not np.isfinite(v) else float(v) for v in getattr(bins, k)]
            for k in ("confidence", "accuracy", "count")}


def paired_summary(records: Sequence[dict], method: str, reference: str = REFERENCE,
                   stratum: str | None = None, n_boot: int = 2000,
                   seed: int | None = 0) -> dict[str, Any]:
    """``method - reference`` per metric of :data:`PAIRED_KEYS` on the cases both scored
    (matched by ``case_id``; the stratum is the case's, the same for both), with a bootstrap
    over tracks: ``{"vs": reference, "n_cases": n, key: {"diff", "ci95", "n", "n_clusters"}}``
    (a key is None when no case has it)."""
    ref = {r["case_id"]: r for r in method_records(records, reference, stratum)}
    rows = [r for r in method_records(records, method, stratum) if r["case_id"] in ref]
    out: dict[str, Any] = {"vs": reference, "n_cases": len(rows)}
    for key in PAIRED_KEYS:
        pairs = [(r[key], ref[r["case_id"]][key], r["track_id"]) for r in rows
                 if r.get(key) is not None and ref[r["case_id"]].get(key) is not None]
        if not pairs:
            out[key] = None
            continue
        a, b, g = zip(*pairs)
        out[key] = M.paired_difference(np.array(a, dtype=np.float64),
                                       np.array(b, dtype=np.float64),
                                       np.array([str(x) for x in g]), n_boot=n_boot, seed=seed)
    return out


def reliability_pairs(records: Sequence[dict], method: str,
                      stratum: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(confidences, hits)`` pooled over the cases of one method (reliability diagram)."""
    pairs = [p for r in method_records(records, method, stratum) for p in r.get("calib", [])]
    return (np.array([w for w, _ in pairs]), np.array([h for _, h in pairs], dtype=bool))


def results_table(records: Sequence[dict], methods: Sequence[str], *, dataset: str,
                  protocol: str, folds: int, seed: int,
                  fit_time_s: Mapping[str, Sequence[float]] | None = None,
                  skipped: Sequence[str] = (), n_boot: int = 2000) -> dict[str, Any]:
    """The JSON document of a comparison: header fields and one summary row per method.

    Each row gets ``strata`` (a summary per stratum) for the ``sliding`` protocol or
    whenever the records have more than one stratum, and, when the reference ``CVM`` is among
    the methods, every other row gets ``paired`` (:func:`paired_summary`, overall and under
    ``paired["strata"]`` per stratum); likewise ``paired_base_rates`` against ``Base rates``.
    """
    fit_time_s = fit_time_s or {}
    strata = sorted({r["stratum"] for r in records})
    rows = []
    for m in methods:
        times = fit_time_s.get(m, [])
        row = summarize_records(records, m, n_boot=n_boot, seed=seed, fit_times=times)
        if protocol == "sliding" or len(strata) > 1:
            row["strata"] = {s: summarize_records(records, m, s, n_boot, seed, times)
                             for s in strata}
        for ref, key in ((REFERENCE, "paired"), (BASE_RATES, "paired_base_rates")):
            if m != ref and ref in methods:
                row[key] = paired_summary(records, m, ref, None, n_boot, seed)
                row[key]["strata"] = {s: paired_summary(records, m, ref, s, n_boot, seed)
                                      for s in strata}
        rows.append(row)
    return {"dataset": dataset, "protocol": protocol,
            "n_cases": len({r["case_id"] for r in records}), "folds": folds, "seed": seed,
            "rows": rows, "skipped": list(skipped)}


_MD_COLUMNS = (("accuracy_pct", "Accuracy (%)", 1), ("mhd_m", "MHD (m)", 2),
               ("auc_m2", "AUC (m²)", 1), ("ade_m", "ADE (m)", 2), ("fde_m", "FDE (m)", 2),
               ("nll", "NLL", 2), ("brier", "Brier", 3), ("ece", "ECE", 3),
               ("time_s", "Time (s)", 4))
#: The intent and spatial columns (a second table of each block).
_MD_CALIBRATION = (("ece_merged", "ECE merged", 3),
                   ("intent_log_score", "Intent log score", 3), ("intent_brier", "Intent Brier", 3),
                   ("intent_ece", "Intent ECE", 3), ("coverage_80", "Cover. 80%", 3),
                   ("coverage_95", "Cover. 95%", 3), ("energy_score", "Energy score (m)", 3))


def _md_cell(row: Mapping[str, Any], key: str, nd: int) -> str:
    v = row.get(key)
    if v is None:
        return "–"
    lo, hi = row.get("ci95", {}).get(key, (None, None))
    if lo is None:
        return f"{v:.{nd}f}"
    return f"{v:.{nd}f} [{lo:.{nd}f}, {hi:.{nd}f}]"


def _md_block(rows: Sequence[Mapping[str, Any]], title: str) -> str:
    lines = [f"**{title}**"]
    for cols in (_MD_COLUMNS, _MD_CALIBRATION):
        if not any(r.get(k) is not None for r in rows for k, _, _ in cols):
            continue
        lines += ["", "| Method | n | " + " | ".join(c[1] for c in cols) + " |",
                  "|---|---|" + "---|" * len(cols)]
        for r in rows:
            lines.append(f"| {r['method']} | {r['n_cases']} | "
                         + " | ".join(_md_cell(r, k, nd) for k, _, nd in cols) + " |")
    return "\n".join(lines)


def _paired_cell(p: Mapping[str, Any] | None, nd: int) -> str:
    if not p:
        return "–"
    lo, hi = p["ci95"]
    return f"{p['diff']:+.{nd}f} [{lo:+.{nd}f}, {hi:+.{nd}f}]"


def _paired_block(rows: Sequence[Mapping[str, Any]], strata: Sequence[str],
                  key: str = "paired") -> str:
    ref = rows[0][key]["vs"]
    cols = [("accuracy_pct", "Δ accuracy (points)", 1), ("fde_m", "Δ FDE (m)", 2),
            ("nll", "Δ NLL", 2), ("intent_log_score", "Δ intent log score", 3),
            ("intent_brier", "Δ intent Brier", 3), ("energy_score", "Δ energy score", 3)]
    head = "| Method | stratum | n | " + " | ".join(c[1] for c in cols) + " |"
    lines = [f"**paired differences against {ref}** (method − {ref}; 95% bootstrap CI over "
             "tracks)", "", head, "|---|---|---|" + "---|" * len(cols)]
    for r in rows:
        for s, p in [("all", r[key])] + [(s, r[key].get("strata", {}).get(s))
                                         for s in strata]:
            if p:
                lines.append(f"| {r['method']} | {s} | {p['n_cases']} | "
                             + " | ".join(_paired_cell(p.get(k), nd) for k, _, nd in cols)
                             + " |")
    return "\n".join(lines)


def table_markdown(table: Mapping[str, Any]) -> str:
    """A Markdown rendering of :func:`results_table` (means with 95% intervals)."""
    split = (f"{table['folds']}-fold track-level CV (seed {table['seed']})" if table["folds"] > 1
             else "fitted on the source, tested on every target case")
    out = [f"Dataset `{table['dataset']}`, protocol `{table['protocol']}`, {split}, "
           f"{table['n_cases']} cases; mean [95% bootstrap CI].", ""]
    out.append(_md_block(table["rows"], "all cases"))
    strata = sorted({s for r in table["rows"] for s in r.get("strata", {})})
    for s in strata:
        out += ["", _md_block([r["strata"][s] for r in table["rows"]
                               if s in r.get("strata", {})], f"stratum: {s}")]
    for key in ("paired", "paired_base_rates"):
        paired = [r for r in table["rows"] if r.get(key)]
        if paired:
            out += ["", _paired_block(paired, strata, key)]
    if table.get("skipped"):
        out += ["", "Skipped: " + "; ".join(table["skipped"])]
    return "\n".join(out) + "\n"
