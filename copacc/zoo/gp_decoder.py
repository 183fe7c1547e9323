"""A Gaussian-process residual decoder: the hybrid's decoder stage as a GP, not a network.

The paper's 1D-CNN learns ``r_hat(x, y)`` from ~100 residual curves, which is little data for a
network; a Gaussian process with automatic relevance determination is the small-data regressor of
choice and, as an end-to-end model (:class:`~copacc.zoo.probabilistic.GprProfile`), is the strongest
baseline of the zoo. :class:`GprDecoder` puts the same model in the decoder slot, so the hybrid can
be compared with the GPR with the *only* difference being the cluster structure (centroid + label).

Design: the context and the cluster label enter one GP input ``[x, onehot(y)]`` (N, F + K), as in
:class:`~copacc.zoo.decoders.RidgeDecoder`; the residual curves are reduced to their first
``n_components`` principal components with one ARD-RBF GP each (the construction and its reasons are
those of :class:`~copacc.zoo.probabilistic.GprProfile`, which this class fits on the design). The
one-hot columns get their own length scales, so the GP learns how much the label matters; with a
single cluster they are constant and carry nothing.

Examples
--------
>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> X, lab = rng.uniform(-2, 2, size=(40, 2)), np.arange(40) % 2
>>> R = (np.sin(X[:, :1]) + 0.5 * lab[:, None]) * np.sin(np.linspace(0, np.pi, 30))   # (40, 30)
>>> dec = GprDecoder(n_components=2, random_state=0).fit(X, R, lab)
>>> float(np.abs(dec.predict(X, lab) - R).max()) < 0.05
True
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from copacc.zoo._params import check_int_param, check_random_state_param
from copacc.zoo.decoder_base import BaseResidualDecoder, _one_hot
from copacc.zoo.probabilistic import GprProfile

__all__ = ["GprDecoder"]


class GprDecoder(BaseResidualDecoder):
    """Gaussian process regression from [context, one-hot label] to the residual curve (PCA basis).

    Parameters
    ----------
    n_components : int, default=8
        PCA components of the residual curves, one GP each (>= 1); clipped to ``min(N, L)``.
    n_restarts_optimizer : int, default=0
        Extra restarts of each GP's kernel-hyperparameter optimiser (>= 0).
    random_state : int or None, default=None
        Seed of those restarts.

    Attributes
    ----------
    gpr_ : GprProfile
        The fitted GP regression on the design ``[x, onehot(label)]`` (N, F + K).
    classes_ : ndarray of int
        Labels seen in ``fit``.

    Examples
    --------
    >>> import numpy as np
    >>> X, lab = np.linspace(-1, 1, 12)[:, None], np.arange(12) % 3
    >>> dec = GprDecoder(n_components=1, random_state=0).fit(X, np.zeros((12, 5)) + lab[:, None], lab)
    >>> np.round(dec.predict([[0.0]], [2]), 2)
    array([[2., 2., 2., 2., 2.]])
    """

    _tags: ClassVar[dict[str, Any]] = {"cost": "slow"}

    @classmethod
    def get_test_params(cls) -> dict[str, Any]:
        """Small arguments for the estimator checks and smoke tests."""
        return {"n_components": 2, "random_state": 0}

    def __init__(self, n_components: int = 8, n_restarts_optimizer: int = 0,
                 random_state: int | None = None) -> None:
        self.n_components = n_components
        self.n_restarts_optimizer = n_restarts_optimizer
        self.random_state = random_state

    def _check_params(self) -> None:
        check_int_param("n_components", self.n_components, 1)
        check_int_param("n_restarts_optimizer", self.n_restarts_optimizer, 0)
        check_random_state_param(self.random_state)

    def _design(self, X: np.ndarray, labels: np.ndarray) -> np.ndarray:
        return np.hstack([X, _one_hot(labels, self.classes_)])          # (n, F + K)

    def _fit(self, X: np.ndarray, R: np.ndarray, labels: np.ndarray) -> None:
        self.gpr_ = GprProfile(n_components=self.n_components, n_restarts_optimizer=self.n_restarts_optimizer,
                               random_state=self.random_state).fit(self._design(X, labels), R)

    def _predict(self, X: np.ndarray, labels: np.ndarray) -> np.ndarray:
        return np.asarray(self.gpr_.predict(self._design(X, labels))).reshape(len(X), self.L_)
