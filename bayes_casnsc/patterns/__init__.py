"""GP motion patterns: what they learn from, how they are fitted, how they are evaluated.

``data``  the training samples of each pattern ``(i, j)`` from a segmentation
``gp``    gpytorch ExactGP pairs with ARD-RBF kernels, fitted in batches on centred inputs
          (:class:`InputTransform`); the cached posterior :class:`GPPosterior`; the
          velocity log likelihood (eq. 3)
``mll``   the exact marginal likelihood of a batch of GPs and its gradient in closed form
          (what the fit's Adam steps use)
``bank``  every pattern's cached posterior as padded tensors for the batched path, with exact
          or fast (low-rank) predictive variances
``lowrank`` the low-rank caches of ``A^{-1}`` of the fast variances (LOVE's Lanczos cache,
          the truncated and the deflated eigendecomposition)
"""

from .bank import GPBank, GPEntries, entry_layout
from .data import pattern_data
from .gp import (
    GPConfig,
    GPPosterior,
    InputTransform,
    VelocityGP,
    fit_motion_gp,
    fit_motion_gps,
    subsample_indices,
    velocity_log_likelihood,
)

__all__ = ["GPBank", "GPConfig", "GPEntries", "GPPosterior", "InputTransform", "VelocityGP",
           "entry_layout", "fit_motion_gp", "fit_motion_gps", "pattern_data",
           "subsample_indices", "velocity_log_likelihood"]
