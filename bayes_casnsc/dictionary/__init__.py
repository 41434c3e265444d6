"""ASNSC's motion primitives: the grid encoding, the sparse dictionary, the segmentation.

``grid``          the spatial grid and the trajectory -> ``[v_x, v_y, a]`` vector encoding
``sparse_coding`` semi-nonnegative sparse dictionary learning (torch)
``segmentation``  the atom label of every training sample and the transition counts ``T``
"""

from .grid import GridSpec, encode_tracks
from .segmentation import Segmentation, runs, segment_tracks
from .sparse_coding import DictionaryConfig, SparseDictionary

__all__ = ["DictionaryConfig", "GridSpec", "Segmentation", "SparseDictionary", "encode_tracks", "runs", "segment_tracks"]
