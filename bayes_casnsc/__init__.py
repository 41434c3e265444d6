"""bayes_casnsc: context-aware pedestrian motion prediction at signalized intersections.

ASNSC (Chen, Liu & How, ICRA 2016) and CASNSC (Habibi, Jaipuria & How): a semi-nonnegative
sparse dictionary of motion primitives, transition counts between them, and GP motion
patterns over context features, giving a weighted set of 5 s futures from 2.5 s of
observation.

Quick start::

    from bayes_casnsc import CASNSC
    from bayes_casnsc.data.synthetic import make_dataset

    ds = make_dataset(seed=0)
    model = CASNSC(feature_set="asnsc").fit(ds.train, ds.scene)
    win = ds.test[0].window(ds.test[0].info["decision_time"])
    pred = model.predict(win.observed, ds.scene, win.t_now)   # pred.paths : (J, 50, 2)
"""

from .baselines import ConstantVelocity
from .data.tracks import Track, TrackSet, Window
from .features import FeatureSet, available_feature_sets, get_feature_set, register_feature_set
from .prediction import PredictionSet
from .casnsc import CASNSC
from .exceptions import BayesCasnscError, DataError, NotFittedError, ParameterError
from .scene import Scene, SceneMap, SignalState, SignalTimeline

__version__ = "0.1.0"

__all__ = [
    "CASNSC", "ConstantVelocity", "FeatureSet", "NotFittedError", "PredictionSet", "Scene",
    "SceneMap", "SignalState", "SignalTimeline", "Track", "TrackSet", "Window",
    "available_feature_sets", "get_feature_set", "register_feature_set",
]
