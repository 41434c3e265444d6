"""The CASNSC estimator and its stages.

``estimator``    :class:`CASNSC`: parameters, ``fit``, ``predict``/``predict_batch``
``fitting``      the stages of ``fit``: tracks, dictionary and segmentation, GP patterns,
                 the Bayesian transition model
``candidates``   the candidate rows of a prediction and their log prior
``rollout``      the rollout step rule and its batched form
``batch``        the stages of ``predict_batch``
``tempering``    B-CASNSC's likelihood temperature and std factor, fitted on training data
``novelty``      the threshold that flags observations unlike the training windows
``persistence``  model files
``reference``    Algorithm 1 step by step with the stock gpytorch models (benchmark baseline)
"""

from .estimator import CASNSC

__all__ = ["CASNSC"]
