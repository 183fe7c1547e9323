"""The former name of :mod:`copacc.zoo.decoders`, kept so that models logged before the rename still load.

A pickled ridge, kNN, MLP or centroid decoder names the module it was defined in; this module gives
those names the classes of :mod:`copacc.zoo.decoders`. New code imports from there.

Examples
--------
>>> from copacc.zoo import basic_decoders, decoders
>>> basic_decoders.RidgeDecoder is decoders.RidgeDecoder
True
"""

from copacc.zoo.decoders import BaseResidualDecoder, CentroidDecoder, KnnDecoder, MlpDecoder, RidgeDecoder, check_labels

__all__ = ["BaseResidualDecoder", "CentroidDecoder", "KnnDecoder", "MlpDecoder", "RidgeDecoder", "check_labels"]
