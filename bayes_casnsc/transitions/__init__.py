"""Transitions between motion primitives: the paper's counts and the Bayesian model (Pyro).

- :mod:`.counts`: the paper's candidate set and count prior;
- :mod:`.context`: the context features ``phi(c)`` of a transition;
- :mod:`.data`: transition rows of a segmentation and the supports ``S_k``;
- :mod:`.model`: the Pyro model and its flattened support layout;
- :mod:`.inference`: SVI and NUTS;
- :mod:`.bayes`: the estimator, :class:`BayesianTransitionModel`, and its configuration;
- :mod:`.reports`: its Markdown summary and context-effect plot;
- :mod:`.comparison`: models with different context features compared by PSIS-LOO (ArviZ).
"""

from .bayes import BayesianTransitionModel
from .comparison import compare_feature_sets, compare_models, counts_only
from .config import TransitionModelConfig
from .context import CONTEXT_FEATURES, context_feature_names, transition_context
from .counts import COUNT_FLOOR, candidate_set, count_log_prior
from .data import TransitionData, support_from_counts, support_from_data, transition_dataset
from .reports import plot_context_effect, summary_markdown

__all__ = [
    "CONTEXT_FEATURES", "TransitionData", "transition_context", "transition_dataset",
    "support_from_counts", "support_from_data", "TransitionModelConfig",
    "BayesianTransitionModel", "plot_context_effect",
    "context_feature_names", "summary_markdown",
    "COUNT_FLOOR", "candidate_set", "count_log_prior",
    "compare_models", "compare_feature_sets", "counts_only",
]
