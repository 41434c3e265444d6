"""The Bayesian transition model: context-dependent next-atom probabilities (Pyro).

:class:`BayesianTransitionModel` fits the model of :mod:`.model` (biases around the log
smoothed counts and context weights, with contrasts over each source's support and pooled
per-feature scales) to :class:`~.data.TransitionData` by SVI or NUTS (:mod:`.inference`), and
predicts ``p(j | k, c)`` over each source's support ``S_k`` from the posterior draws.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch

from ..exceptions import DataError, NotFittedError
from ..validation import check_choice, check_instance
from .config import TransitionModelConfig
from .context import check_phi
from .data import (
    TransitionData,
    check_source,
    check_support,
    support_counts,
    support_from_data,
    support_positions,
)
from .inference import fit_posterior
from .model import (
    SupportLayout,
    build_layout,
    masked_logits,
    model_args,
    pair_draws,
    source_proba,
)
from .reports import summary_markdown

__all__ = ["BayesianTransitionModel"]


class BayesianTransitionModel:
    """Posterior over context-dependent next-atom probabilities (scikit-learn style).

    Parameters
    ----------
    config : TransitionModelConfig, optional

    Attributes (after :meth:`fit`)
    ------------------------------
    support_ : dict k -> tuple of candidate atoms ``S_k`` (output column order)
    feature_names_ : tuple of p str
    counts_ : dict k -> (J_k,) int array, ``n_kj`` over ``S_k``
    layout_ : SupportLayout, the flattened supports
    b_samples_ : (S, M) tensor, posterior draws of the biases of the flattened pairs
    w_samples_ : (S, M, p) tensor, posterior draws of the context weights (summing to zero
        over each source's candidates)
    tau_samples_ : (S, p) tensor (pooling) or None
    pairs_ : list of M ``(k, j)``, the flattened support pairs of sources with ``J_k >= 2``
    n_rows_ : int, rows used; ``n_dropped_`` rows dropped as outside the support
    source_rows_ : dict k -> int, rows of each source; ``phi_mean_`` dict k -> (p,) their
        mean context
    losses_ : list of float, the ELBO loss per SVI step (SVI)
    diagnostics_ : dict site -> {"ess_min", "ess_median", "r_hat_max"} (NUTS), plus
        ``"divergences"`` and ``"step_size"``
    mcmc_samples_ : dict site -> tensor, the raw NUTS draws (None after SVI)
    train_rows_ : ``(rows (N,), y (N,), phi (N, p))`` arrays, the modelled training rows (their
        source's row in the layout table, the target's position in the support, the context),
        for the pointwise log likelihood of :meth:`to_inference_data`
    fit_time_s_ : float
    """

    def __init__(self, config: TransitionModelConfig | None = None):
        self.config = config

    def __repr__(self) -> str:
        return f"BayesianTransitionModel({self._config!r})"

    @property
    def _config(self) -> TransitionModelConfig:
        return TransitionModelConfig() if self.config is None else self.config

    def _check_fitted(self) -> None:
        if not hasattr(self, "b_samples_"):
            raise NotFittedError(f"{type(self).__name__} is not fitted yet; call fit(data, support) first")

    # ------------------------------------------------------------------ fit
    def fit(self, data: TransitionData, support: Mapping[int, Sequence[int]] | None = None,
            unsupported: str = "error") -> BayesianTransitionModel:
        """Infer the posterior of ``b`` and ``w``.

        Parameters
        ----------
        data : TransitionData, ``N`` rows with ``p >= 1`` features
        support : dict k -> sequence of allowed next atoms ``S_k`` (including ``k`` for stay);
            defaults to the observed targets of each source (:func:`~.data.support_from_data`)
        unsupported : ``"error"`` (default) or ``"drop"``: what to do with rows whose source
            or target lies outside the support

        Returns
        -------
        self
        """
        cfg = self._config
        check_instance("config", cfg, TransitionModelConfig)
        t0 = time.perf_counter()
        check_instance("data", data, TransitionData)
        if data.n_features == 0:
            raise DataError("data has no context features (p = 0)")
        check_choice("unsupported", unsupported, ("error", "drop"))
        sup = check_support(support_from_data(data) if support is None else support)
        keep, pos = support_positions(data, sup, unsupported)
        counts = support_counts(data, sup, keep)
        layout = build_layout(sup, counts, cfg.pseudo_count)
        args = model_args(layout, data.source[keep], pos[keep], data.phi[keep],
                          cfg.sigma_b, cfg.tau, cfg.pooling)
        samples, diagnostics = fit_posterior(args, cfg)
        self.b_samples_, self.w_samples_, self.tau_samples_ = pair_draws(
            samples, layout, cfg.sigma_b, cfg.tau, data.n_features)
        self.losses_ = list(diagnostics.get("losses", []))
        self.diagnostics_ = {k: v for k, v in diagnostics.items() if k != "losses"}
        self.mcmc_samples_ = ({k: v.clone() for k, v in samples.items()}
                              if cfg.inference == "nuts" and layout.n_pairs else None)
        self._set_layout(layout, counts)
        self.train_rows_ = (args.rows.numpy().copy(), args.y.numpy().copy(),
                            args.phi.numpy().copy())
        self.feature_names_ = tuple(data.feature_names)
        self.n_rows_ = int(keep.sum())
        self.n_dropped_ = int((~keep).sum())
        self.source_rows_ = {k: int(np.sum((data.source == k) & keep)) for k in sup}
        self.phi_mean_ = {k: (data.phi[(data.source == k) & keep].mean(0)
                              if self.source_rows_[k] else np.zeros(data.n_features)) for k in sup}
        self.fit_time_s_ = time.perf_counter() - t0
        return self

    def _set_layout(self, layout: SupportLayout, counts: Mapping[int, np.ndarray]) -> None:
        self.layout_ = layout
        self.support_ = dict(layout.support)
        self.pairs_ = list(layout.pairs)
        self.counts_ = dict(counts)

    # ------------------------------------------------------------------ persistence
    _STATE = ("b_samples_", "w_samples_", "tau_samples_", "feature_names_", "n_rows_",
              "n_dropped_", "fit_time_s_")

    def to_state(self) -> dict:
        """The fitted posterior as plain values and tensors (``torch.save`` with
        ``weights_only=True`` can read it back); SVI losses and NUTS diagnostics are left out."""
        self._check_fitted()
        state = {k: getattr(self, k) for k in self._STATE}
        state["config"] = dict(vars(self._config))
        state["support"] = [[k, list(js)] for k, js in self.support_.items()]
        state["counts"] = [[k, self.counts_[k].tolist()] for k in self.support_]
        state["source_rows"] = [[k, self.source_rows_[k]] for k in self.support_]
        state["phi_mean"] = [[k, self.phi_mean_[k].tolist()] for k in self.support_]
        state["feature_names_"] = list(self.feature_names_)
        rows, y, phi = self.train_rows_
        state["train_rows"] = [torch.from_numpy(rows), torch.from_numpy(y), torch.from_numpy(phi)]
        return state

    @classmethod
    def from_state(cls, state: Mapping[str, Any]) -> BayesianTransitionModel:
        """Rebuild a fitted model written by :meth:`to_state`."""
        model = cls(TransitionModelConfig(**state["config"]))
        for k in cls._STATE:
            setattr(model, k, state[k])
        model.feature_names_ = tuple(state["feature_names_"])
        support = {int(k): tuple(int(j) for j in js) for k, js in state["support"]}
        counts = {int(k): np.asarray(c, dtype=np.int64) for k, c in state["counts"]}
        model._set_layout(build_layout(support, counts, model._config.pseudo_count), counts)
        model.source_rows_ = {int(k): int(n) for k, n in state["source_rows"]}
        model.phi_mean_ = {int(k): np.asarray(v, dtype=np.float64) for k, v in state["phi_mean"]}
        if model.layout_.n_pairs != model.b_samples_.shape[1]:
            raise DataError(f"state has {model.b_samples_.shape[1]} pairs, its support "
                            f"{model.layout_.n_pairs}")
        model.losses_, model.diagnostics_, model.mcmc_samples_ = [], {}, None
        if "train_rows" in state:
            model.train_rows_ = tuple(x.numpy() for x in state["train_rows"])
        return model

    # ------------------------------------------------------------------ predict
    def predict_proba_samples(self, k: int, phi: np.ndarray) -> np.ndarray:
        """Posterior draws of ``p(j | k, c)`` for ``j`` in ``support_[k]``.

        Parameters
        ----------
        k : int, source atom
        phi : (m, p) array (or (p,) for one context)

        Returns
        -------
        (S, m, J_k) array, rows sum to 1
        """
        self._check_fitted()
        k = check_source(k, self.support_)
        phi = check_phi(phi, self.feature_names_)
        J = len(self.support_[k])
        if J == 1:
            return np.ones((self.b_samples_.shape[0], phi.shape[0], 1))
        m0 = self.layout_.offset[k]
        return source_proba(self.b_samples_[:, m0:m0 + J], self.w_samples_[:, m0:m0 + J, :], phi)

    def predict_proba(self, k: int, phi: np.ndarray) -> np.ndarray:
        """Posterior predictive mean ``p(j | k, c)``: ``(m, J_k)`` over ``support_[k]``."""
        return self.predict_proba_samples(k, phi).mean(0)

    def log_count_proba(self, k: int) -> np.ndarray:
        """Smoothed count model ``log((n_kj + a) / sum_j' (n_kj' + a))``: ``(J_k,)``."""
        self._check_fitted()
        k = check_source(k, self.support_)
        c = self.counts_[k] + self._config.pseudo_count
        return np.log(c / c.sum())

    # ------------------------------------------------------------------ ArviZ
    def pointwise_log_likelihood(self) -> np.ndarray:
        """``log p(j_n | k_n, c_n, theta_s)`` of every modelled training row under every
        posterior draw: ``(S, N)``."""
        self._check_fitted()
        if not hasattr(self, "train_rows_"):
            raise NotFittedError("this model has no training rows (a file written before they "
                                 "were stored); refit it")
        rows, y, phi = (torch.from_numpy(a) for a in self.train_rows_)
        lay = self.layout_
        logits = masked_logits(self.b_samples_, self.w_samples_, phi.to(self.b_samples_.dtype),
                               lay.table[rows], lay.mask[rows])  # (S, N, J)
        return torch.log_softmax(logits, -1).gather(
            -1, y.reshape(1, -1, 1).expand(logits.shape[0], -1, 1))[..., 0].numpy()

    def to_inference_data(self):
        """The posterior as an :class:`arviz.InferenceData` (one chain of the draws).

        ``posterior``: ``b`` (dims ``pair``), ``w`` (``pair``, ``feature``) and, with
        pooling, ``tau_f`` (``feature``); ``pair`` is labelled ``"k->j"`` with the coords
        ``source`` and ``target``. ``observed_data`` and ``log_likelihood``: ``y`` over the
        modelled training rows (dim ``transition``, with its ``source``), so that ``az.loo``
        and ``az.compare`` work. ``attrs``: the inference method and its diagnostics.
        Needs the ``arviz`` package.
        """
        import arviz as az

        self._check_fitted()
        pairs = [f"{k}->{j}" for k, j in self.pairs_]
        post = {"b": self.b_samples_.numpy()[None], "w": self.w_samples_.numpy()[None]}
        dims = {"b": ["pair"], "w": ["pair", "feature"], "y": ["transition"]}
        if self.tau_samples_ is not None:
            post["tau_f"] = self.tau_samples_.numpy()[None]
            dims["tau_f"] = ["feature"]
        rows, y, _ = self.train_rows_
        multi = np.array(self.layout_.multi, dtype=np.int64)
        idata = az.from_dict(
            posterior=post, observed_data={"y": y},
            log_likelihood={"y": self.pointwise_log_likelihood()[None]},
            coords={"pair": pairs, "feature": list(self.feature_names_),
                    "transition": np.arange(len(y))}, dims=dims,
            attrs={"inference": self._config.inference,
                   **{k: str(v) for k, v in self.diagnostics_.items()}})
        src = [k for k, _ in self.pairs_]
        tgt = [j for _, j in self.pairs_]
        idata.posterior = idata.posterior.assign_coords(source=("pair", src),
                                                        target=("pair", tgt))
        idata.observed_data = idata.observed_data.assign_coords(
            source=("transition", multi[rows] if len(rows) else multi[:0]))
        return idata

    # ------------------------------------------------------------------ summaries
    def w_summary(self) -> list[dict]:
        """Posterior of every ``w_kjf`` (log-odds per unit of feature ``f`` of ``j`` against the
        average candidate of ``k``; sources with one candidate have none): list of dicts with
        keys ``source``, ``target``,
        ``feature``, ``mean``, ``q05``, ``q95``, ``p_pos`` (posterior probability of ``w > 0``),
        ``n_source`` (rows of the source) and ``n_pair`` (rows ``k -> j``)."""
        self._check_fitted()
        w = self.w_samples_.numpy()
        mean = w.mean(0)
        q05, q95 = np.quantile(w, [0.05, 0.95], axis=0)
        ppos = (w > 0).mean(0)
        rows = []
        for m, (k, j) in enumerate(self.pairs_):
            c = int(self.counts_[k][self.support_[k].index(j)])
            for f, name in enumerate(self.feature_names_):
                rows.append({"source": k, "target": j, "feature": name,
                             "mean": float(mean[m, f]), "q05": float(q05[m, f]),
                             "q95": float(q95[m, f]), "p_pos": float(ppos[m, f]),
                             "n_source": self.source_rows_[k], "n_pair": c})
        return rows

    def summary_markdown(self, min_source_rows: int = 0, only_credible: bool = False,
                         max_rows: int | None = None) -> str:
        """The :meth:`w_summary` table in Markdown (:func:`~.reports.summary_markdown`)."""
        return summary_markdown(self, min_source_rows, only_credible, max_rows)
