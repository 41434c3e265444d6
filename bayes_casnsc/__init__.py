"""bayes_casnsc: context-aware pedestrian motion prediction at signalized intersections.

ASNSC (Chen, Liu & How, ICRA 2016) and CASNSC (Habibi, Jaipuria & How): a semi-nonnegative
sparse dictionary of motion primitives (``dictionary``), transitions between them
(``transitions``: the paper's counts, or a context-conditioned categorical in Pyro) and GP
motion patterns over context features (``patterns``, gpytorch), giving a weighted set of 5 s
futures from 2.5 s of observation (``casnsc.CASNSC``). ``evaluation`` holds the metrics and
protocols of Table I, ``baselines`` the constant-velocity model. ``ARCHITECTURE.md`` beside
this file says where each rule of Algorithm 1 lives.

Quick start::

    from bayes_casnsc import CASNSC
    from bayes_casnsc.data.synthetic import make_dataset

    ds = make_dataset(seed=0)
    model = CASNSC(feature_set="asnsc").fit(ds.train, ds.scene)
    win = ds.test[0].window(ds.test[0].info["decision_time"])
    pred = model.predict(win.observed, ds.scene, win.t_now)   # pred.paths : (J, 50, 2)
"""

from .baselines import ConstantVelocity
from .casnsc import CASNSC
from .data.tracks import Track, TrackSet, Window
from .exceptions import BayesCasnscError, DataError, NotFittedError, ParameterError
from .features import FeatureSet, available_feature_sets, get_feature_set, register_feature_set
from .prediction import PredictionSet
from .scene import Scene, SceneMap, SignalState, SignalTimeline
from .version import __version__ as __version__

__all__ = [
    "BayesCasnscError", "CASNSC", "ConstantVelocity", "DataError", "FeatureSet",
    "NotFittedError", "ParameterError", "PredictionSet", "Scene",
    "SceneMap", "SignalState", "SignalTimeline", "Track", "TrackSet", "Window",
    "available_feature_sets", "get_feature_set", "register_feature_set",
]
