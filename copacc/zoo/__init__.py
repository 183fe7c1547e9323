"""copacc's model zoo: clusterers, K selectors, classifiers, residual decoders and ProfilePredictors.

:mod:`copacc.zoo.registry` lists every component with its slot, config name and tags. Names are
imported on first access, so ``import copacc.zoo.clustering`` does not import torch, tslearn or sktime.
"""

from importlib import import_module
from typing import Any

_WHERE = {
    # clusterers
    "AgglomerativeClusterer": "clustering", "KMeansClusterer": "clustering", "GaussianMixtureClusterer": "clustering",
    "TslearnKMeansClusterer": "ts_clustering", "KShapeClusterer": "ts_clustering", "SktimeClusterer": "ts_clustering",
    "MiniBatchWardClusterer": "scalable_ward",
    # K selection
    "SilhouetteStability": "k_selection", "BestSilhouette": "k_selection", "BicSelection": "k_selection",
    "FixedK": "k_selection", "GapStatistic": "k_selection",
    # classifiers
    "ScaledLogisticRegression": "classifiers", "ScaledKNeighborsClassifier": "classifiers",
    "WindowRocketClassifier": "classifiers",
    # residual decoders
    "CentroidDecoder": "basic_decoders", "RidgeDecoder": "basic_decoders", "KnnDecoder": "basic_decoders",
    "MlpDecoder": "basic_decoders", "Cnn1dDecoder": "decoders", "GprDecoder": "gp_decoder",
    # ProfilePredictors
    "BaseProfilePredictor": "base", "HybridProfilePredictor": "pipeline", "MeanProfile": "end_to_end",
    "RidgeProfile": "end_to_end", "KnnProfile": "end_to_end", "GprProfile": "probabilistic",
    "GmrProfile": "probabilistic",
    "MlpProfile": "mlp_profile",
    # registry
    "REGISTRY": "registry", "components": "registry",
}

__all__ = list(_WHERE)


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(import_module(f"copacc.zoo.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'copacc.zoo' has no attribute {name!r}")
