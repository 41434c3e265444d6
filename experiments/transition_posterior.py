"""Posterior of the Bayesian transition model on the synthetic intersection.

Learns the dictionary and segmentation of the 218 training tracks (``make_dataset(seed=0)``,
``CASNSC(feature_set="casnsc3")`` defaults), builds the transition rows with the signal
context, fits :class:`~bayes_casnsc.transitions.bayes.BayesianTransitionModel` (SVI, the
default config) and writes to ``OUT_DIR`` (default ``experiments/figures``):

- ``transition_posterior.md``: data sizes, fit time, a 5-fold cross-validation by track of
  the held-out log predictive and Brier score (uniform, smoothed counts, the Bayesian model
  with the signal context at the end of the source run, the same read 2.5 s earlier, and
  signals plus curb distances), the pooled scales and the credible context weights;
- ``transition_context_effect.png``: ``p(next atom | atom, signal phase)`` with 90% bands for
  the four source atoms with the strongest effects, and the empirical frequencies.

``--measure`` also compares the inference methods (SVI mean field, SVI low rank, NUTS with
two chains: time, ELBO convergence, ESS, R-hat, agreement of the predictive) and writes
``transition_inference.md`` (about 3 minutes on one CPU thread).

    python experiments/transition_posterior.py [OUT_DIR] [--measure]

With ``CI`` in the environment (the test suite) everything runs on a tiny data set.
"""

import os
import sys
import time
from pathlib import Path

import numpy as np

SMOKE = "CI" in os.environ


def _setup():
    from bayes_casnsc import CASNSC
    from bayes_casnsc.data.synthetic import make_dataset

    if SMOKE:
        ds = make_dataset(seed=1, n_train=40, n_test=5)
        est = CASNSC(feature_set="casnsc3", n_atoms=8, dict_max_iter=30)
    else:
        ds = make_dataset(seed=0)
        est = CASNSC(feature_set="casnsc3")
    t0 = time.perf_counter()
    stage = est.learn_dictionary(ds.train, ds.scene)
    tracks, seg = stage.tracks, stage.segmentation
    return ds, tracks, seg, time.perf_counter() - t0


def _subset(data, keep):
    from bayes_casnsc.transitions import TransitionData

    return TransitionData(data.source[keep], data.target[keep], data.phi[keep],
                          data.feature_names, data.track[keep])


def _scores(model, data, support, count_model=False):
    """Sum of log p and of the Brier score over the rows of ``data``."""
    ll = brier = 0.0
    for k in np.unique(data.source):
        sel = data.source == k
        js = list(support[int(k)])
        y = np.array([js.index(int(j)) for j in data.target[sel]])
        if count_model == "uniform":
            P = np.full((sel.sum(), len(js)), 1.0 / len(js))
        elif count_model:
            P = np.repeat(np.exp(model.log_count_proba(int(k)))[None], sel.sum(), 0)
        else:
            P = model.predict_proba(int(k), data.phi[sel])
        onehot = np.eye(len(js))[y]
        ll += float(np.log(np.maximum(P[np.arange(y.size), y], 1e-300)).sum())
        brier += float(((P - onehot) ** 2).sum())
    return ll, brier


def cross_validate(datasets, support, cfg, n_folds):
    """Held-out mean log predictive and Brier per row, folds by track."""
    from bayes_casnsc.transitions import BayesianTransitionModel

    base = next(iter(datasets.values()))
    fold = np.random.default_rng(0).permutation(base.track.max() + 1) % n_folds
    res = {}
    n = 0
    for f in range(n_folds):
        test = fold[base.track] == f
        n += int(test.sum())
        for name, data in datasets.items():
            m = BayesianTransitionModel(cfg).fit(_subset(data, ~test), support)
            held = _subset(data, test)
            variants = [(name, False)]
            if name == next(iter(datasets)):
                variants = [("uniform", "uniform"), ("smoothed counts", True)] + variants
            for label, cm in variants:
                ll, br = _scores(m, held, support, cm)
                acc = res.setdefault(label, [0.0, 0.0])
                acc[0] += ll
                acc[1] += br
    return {k: (v[0] / n, v[1] / n) for k, v in res.items()}, n


def _empirical(data, k, js):
    """Empirical next-atom frequencies of source ``k`` at complementary phases ``sig_l = -1, 1``."""
    out = {}
    for v in (-1.0, 1.0):
        sel = (data.source == k) & (data.phi[:, 0] == v) & (data.phi[:, 1] == -v)
        if sel.sum():
            out[v] = (np.array([np.mean(data.target[sel] == j) for j in js]), int(sel.sum()))
    return out


def atom_names(tracks, labels):
    """Majority ground-truth route segment of each atom's samples (synthetic data only)."""
    from bayes_casnsc.data.synthetic import segment_name

    if any(tr.labels is None for tr in tracks):
        return {}
    lab = np.concatenate([np.asarray(x) for x in labels])
    true = np.concatenate([np.asarray(tr.labels) for tr in tracks])
    out = {}
    for k in np.unique(lab):
        vals, cnt = np.unique(true[lab == k], return_counts=True)
        out[int(k)] = segment_name(int(vals[np.argmax(cnt)]))
    return out


def phase_table(model, data, atoms, names):
    """Predictive (90% interval) and empirical frequencies at the two complementary phases."""
    L = ["| source | next atom | n(k->j) | p at sig_l = -1, sig_r = +1 | empirical | "
         "p at sig_l = +1, sig_r = -1 | empirical |", "|:---|:---|---:|:---:|---:|:---:|---:|"]
    phi = np.array([[-1.0, 1.0], [1.0, -1.0]])
    for k in atoms:
        P = model.predict_proba_samples(k, phi)
        mean, lo, hi = P.mean(0), *np.quantile(P, [0.05, 0.95], axis=0)
        emp = _empirical(data, k, model.support_[k])
        for c, j in enumerate(model.support_[k]):
            cells = []
            for r, v in enumerate((-1.0, 1.0)):
                e = f"{emp[v][0][c]:.2f} (of {emp[v][1]})" if v in emp else "-"
                cells += [f"{mean[r, c]:.2f} [{lo[r, c]:.2f}, {hi[r, c]:.2f}]", e]
            tgt = "stay" if j == k else f"{j} {names.get(j, '')}"
            L.append(f"| {k} {names.get(k, '')} | {tgt} | {model.counts_[k][c]} | "
                     + " | ".join(cells) + " |")
    return "\n".join(L) + "\n"


def plot_effects(model, data, path, names):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from bayes_casnsc.transitions import plot_context_effect

    strength = {}
    for r in model.w_summary():
        if r["feature"] == "sig_l":
            strength[r["source"]] = max(strength.get(r["source"], 0.0), abs(r["mean"]))
    top = sorted(strength, key=lambda k: -strength[k])[:4]
    fig, axes = plt.subplots(1, max(len(top), 1), figsize=(4.2 * max(len(top), 1), 3.4),
                             squeeze=False)
    for ax, k in zip(axes[0], top):
        plot_context_effect(model, k, "sig_l", values=np.linspace(-1, 1, 9),
                            base_phi=np.zeros(model.w_samples_.shape[-1]),
                            link={"sig_r": -1.0}, ax=ax, atom_names=names)
        for v, (freq, cnt) in _empirical(data, k, model.support_[k]).items():
            for c, line in enumerate(ax.get_lines()[::2][:len(freq)]):
                ax.scatter([v], [freq[c]], color=line.get_color(), marker="x", s=12 + 3 * cnt,
                           zorder=5)
    fig.suptitle("p(next atom | atom, complementary signal phase); x: empirical frequency, "
                 "dotted: smoothed counts", fontsize="small")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return top


def measure(data, support, out, lines_out):
    """SVI vs NUTS on the same data: time, ELBO, ESS, R-hat, agreement."""
    import torch
    from pyro.ops.stats import effective_sample_size, split_gelman_rubin

    from bayes_casnsc.transitions import BayesianTransitionModel, TransitionModelConfig

    L = ["# Bayesian transition model: SVI vs NUTS", "",
         f"{len(data)} rows, {len(model_pairs(support))} support pairs, features "
         f"{data.feature_names}; 1 CPU thread.", "",
         "| inference | fit time (s) | ELBO loss (last 100 steps) | ELBO at 50% / 75% of the steps |",
         "|:---|---:|---:|---:|"]
    fits = {}
    svi_cfgs = {"AutoNormal, 1000 steps, lr 0.03 (default)": TransitionModelConfig(),
                "AutoNormal, 2000 steps, lr 0.03": TransitionModelConfig(svi_steps=2000),
                "AutoLowRankMVN, 2000 steps, lr 0.01": TransitionModelConfig(
                    guide="lowrank", svi_steps=2000, svi_lr=0.01),
                "AutoMultivariateNormal, 2000 steps, lr 0.01": TransitionModelConfig(
                    guide="mvn", svi_steps=2000, svi_lr=0.01)}
    if SMOKE:
        svi_cfgs = {"AutoNormal, 100 steps": TransitionModelConfig(svi_steps=100, num_samples=50)}
    for name, cfg in svi_cfgs.items():
        m = BayesianTransitionModel(cfg).fit(data, support)
        fits[name] = m
        lo = np.array(m.losses_)
        n = lo.size

        def win(a, lo=lo):
            return lo[max(0, a - 50):a + 50].mean()

        L.append(f"| SVI {name} | {m.fit_time_s_:.1f} | {lo[-100:].mean():.1f} | "
                 f"{win(n // 2):.1f} / {win(3 * n // 4):.1f} |")
    warm, draws = (20, 20) if SMOKE else (300, 400)
    chains = []
    for seed in (0, 1):
        cfg = TransitionModelConfig(inference="nuts", nuts_warmup=warm, nuts_samples=draws, seed=seed)
        chains.append(BayesianTransitionModel(cfg).fit(data, support))
    t_nuts = [c.fit_time_s_ for c in chains]
    L += ["", f"NUTS: 2 chains x ({warm} warmup + {draws} draws), fit times "
          f"{t_nuts[0]:.1f} s and {t_nuts[1]:.1f} s; divergences "
          f"{[c.diagnostics_['divergences'] for c in chains]}; step sizes "
          f"{[round(c.diagnostics_['step_size'], 3) for c in chains]}.", "",
          "| site | dims | bulk ESS min | median | split R-hat max |", "|:---|---:|---:|---:|---:|"]
    sites = {s: torch.stack([c.mcmc_samples_[s] for c in chains]) for s in chains[0].mcmc_samples_}
    sites["w"] = torch.stack([c.w_samples_ for c in chains])
    for s, x in sites.items():
        x = x.reshape(2, x.shape[1], -1)
        ess = effective_sample_size(x, chain_dim=0, sample_dim=1)
        rh = split_gelman_rubin(x, chain_dim=0, sample_dim=1)
        L.append(f"| {s} | {x.shape[-1]} | {float(ess.min()):.0f} | {float(ess.median()):.0f} | "
                 f"{float(rh.max()):.3f} |")
    # pooled NUTS posterior in one model object, for the agreement check
    nuts = chains[0]
    nuts.b_samples_ = torch.cat([c.b_samples_ for c in chains])
    nuts.w_samples_ = torch.cat([c.w_samples_ for c in chains])
    grid = np.array([(a, b) for a in (-1, 0, 1) for b in (-1, 0, 1)], dtype=float)
    seen = np.unique(data.phi, axis=0)
    L += ["", "Agreement with NUTS (two chains pooled): absolute difference of the posterior "
          "predictive means over all sources, at the signal combinations seen in the data and "
          "at all 9; largest difference of the posterior means of w; median ratio of the "
          "posterior sd of w (NUTS / SVI); posterior median of tau_f.", "",
          "| SVI | max / mean dp (seen) | max / mean dp (all 9) | max dw | sd ratio | tau_f |",
          "|:---|---:|---:|---:|---:|:---|"]

    def dps(m, G):
        return np.concatenate([np.abs(m.predict_proba(k, G) - nuts.predict_proba(k, G)).ravel()
                               for k in m.support_ if len(m.support_[k]) > 1])

    for name, m in list(fits.items()) + [("NUTS (reference)", nuts)]:
        d1, d9 = dps(m, seen), dps(m, grid)
        dw = float((m.w_samples_.mean(0) - nuts.w_samples_.mean(0)).abs().max())
        ratio = float((nuts.w_samples_.std(0) / m.w_samples_.std(0)).median())
        tau = ("" if m.tau_samples_ is None else
               ", ".join(f"{v:.2f}" for v in np.median(m.tau_samples_.numpy(), 0)))
        L.append(f"| {name} | {d1.max():.3f} / {d1.mean():.4f} | {d9.max():.3f} / {d9.mean():.4f} "
                 f"| {dw:.2f} | {ratio:.2f} | {tau} |")
    text = "\n".join(L) + "\n"
    (out / "transition_inference.md").write_text(text)
    lines_out.append(text)


def model_pairs(support):
    return [(k, j) for k, js in support.items() if len(js) > 1 for j in js]


def main(argv):
    from bayes_casnsc.transitions import (
        BayesianTransitionModel,
        TransitionModelConfig,
        support_from_counts,
        transition_dataset,
    )

    args = [a for a in argv if not a.startswith("--")]
    out = Path(args[0]) if args else Path(__file__).resolve().parent / "figures"
    out.mkdir(parents=True, exist_ok=True)
    ds, tracks, seg, t_dict = _setup()
    data = transition_dataset(tracks, seg.labels, ds.scene, ("signals",))
    data_c = transition_dataset(tracks, seg.labels, ds.scene, ("signals", "curbs"))
    data_lead = transition_dataset(tracks, seg.labels, ds.scene, ("signals",), lead_s=2.5)
    support = support_from_counts(seg.transitions, seg.ends)
    cfg = TransitionModelConfig(svi_steps=150, num_samples=100) if SMOKE else TransitionModelConfig()
    model = BayesianTransitionModel(cfg).fit(data, support)
    K = seg.transitions.shape[0]
    n_multi = sum(len(v) > 1 for v in support.values())
    cv, n_cv = cross_validate({"Bayesian, signals": data,
                               "Bayesian, signals read 2.5 s before the transition": data_lead,
                               "Bayesian, signals + curbs": data_c},
                              support, cfg, 2 if SMOKE else 5)
    names = atom_names(tracks, seg.labels)
    top = plot_effects(model, data, out / "transition_context_effect.png", names)
    L = ["# Bayesian transition model on the synthetic intersection", "",
         f"{len(tracks)} training tracks, K = {K} atoms (dictionary + segmentation "
         f"{t_dict:.1f} s), {len(data)} transition rows ({int((data.source == data.target).sum())} "
         f"stay rows), {n_multi} sources with two or more candidates, "
         f"{len(model_pairs(support))} support pairs. Fit ({cfg.inference}, "
         f"{cfg.svi_steps} steps, {cfg.num_samples} draws): {model.fit_time_s_:.1f} s.", "",
         f"## Held-out transitions ({'2' if SMOKE else '5'}-fold CV by track, {n_cv} rows)", "",
         "| model | mean log p(next atom) | Brier |", "|:---|---:|---:|"]
    for name, (ll, br) in cv.items():
        L.append(f"| {name} | {ll:.3f} | {br:.3f} |")
    L += ["", "## Context weights with a 90% interval excluding 0 (signals model)", "",
          "sig_l / sig_r: green level of the nearest corner's first / second crosswalk "
          "(-1 red, 0 yellow or unknown, +1 green) at the end of the source run.", "",
          model.summary_markdown(only_credible=True),
          "## Posterior predictive at the two complementary signal phases", "",
          "Atoms named by the majority ground-truth route segment of their samples; mean and "
          "90% interval of p(next atom | atom, phase); the empirical frequencies of the training "
          "rows with that phase.", "",
          phase_table(model, data, top, names),
          f"Figure: `transition_context_effect.png` (source atoms {top})."]
    text = "\n".join(L) + "\n"
    (out / "transition_posterior.md").write_text(text)
    lines = [text]
    if "--measure" in argv:
        measure(data, support, out, lines)
    print("\n".join(lines))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
