"""The CoP-ACC hybrid ProfilePredictor: cluster -> classify -> residual decoder.

``fit(X, A)``:

1. K from the K selector on the training profiles ``A`` (N × L);
2. the clusterer with that K gives labels ``y`` and centroids ``a*_k`` (K × L, member means);
3. the classifier learns ``x -> y`` on the training contexts ``X`` (N × 11);
4. residuals ``r_i = a_i - a*_{y_i}``; the decoder learns ``(x, label) -> r``, with the *true* labels
   (``train_labels="true"``, what the paper's Eq. for r_i implies) or out-of-fold predicted labels
   ``ŷ_i`` (``"predicted"``, with ``r_i = a_i - a*_{ŷ_i}``, so that the decoder sees the classifier's
   errors at training time; the paper's overview says the regressor is "conditioned on ... the
   predicted cluster label", its equation uses the true one).

``predict(X)`` returns ``a*_{ŷ} + r̂(x, ŷ)`` with ``ŷ`` the classifier's label (``prediction="hard"``,
the paper's), or the classifier-probability-weighted mixture ``Σ_k p_k(x) (a*_k + r̂(x, k))``
(``prediction="soft"``: the expected profile under the classifier's belief, which hedges between
clusters where the context is ambiguous instead of committing to one centroid).

``predict_dist(X)`` is the predictive distribution (:class:`~copacc.zoo.distribution.ProfileDistribution`):
the mixture over the classifier's clusters with weights ``p_k(x)`` (``predict_proba``), component
means ``a*_k + r̂(x, k)`` and per-cluster, per-point standard deviations ``resid_std_`` (K, L) — the
within-cluster spread of the training profiles around their centroid (see
:class:`HybridProfilePredictor`). Its mean is the ``prediction="soft"`` profile whatever
``prediction`` is; ``predict`` is not changed by it.

A classifier that reads the raw pre-manoeuvre signals (tag ``input = "windows"``, e.g. the
ROCKET-family classifier) gets the EventSet's context windows, passed as ``windows=`` (N, C, T) to
``fit`` and every predict method; the decoder always reads the 11 context features. ``predict_centroid``
is the centroid-only baseline, ``predict_cluster_proba`` the classifier's cluster probabilities, and
``predict_with_labels`` evaluates with given (e.g. oracle) labels.

Examples
--------
>>> import numpy as np
>>> from sklearn.tree import DecisionTreeClassifier
>>> from copacc.zoo.clustering import AgglomerativeClusterer
>>> from copacc.zoo.k_selection import FixedK
>>> from copacc.zoo.decoders import CentroidDecoder
>>> rng = np.random.default_rng(0)
>>> X = rng.normal(size=(40, 3)); A = np.where(X[:, :1] > 0, 1.0, 0.0) + 0.01 * rng.normal(size=(40, 8))
>>> p = HybridProfilePredictor(AgglomerativeClusterer(), FixedK(2), DecisionTreeClassifier(random_state=0),
...                            CentroidDecoder()).fit(X, A)
>>> p.predict(X).shape, p.k_
((40, 8), 2)
>>> d = p.predict_dist(X[:2])
>>> (d.M, d.C, d.L), d.weights.round(2).tolist()
((2, 2, 8), [[1.0, 0.0], [1.0, 0.0]])
"""

from __future__ import annotations

import time
from typing import Any, ClassVar

import numpy as np
from sklearn.base import clone
from sklearn.model_selection import StratifiedKFold, cross_val_predict
from sklearn.utils.validation import check_is_fitted

from copacc.zoo.base import BaseProfilePredictor, check_inputs, input_kind
from copacc.zoo.distribution import PredictiveDistributionMixin, ProfileDistribution

__all__ = ["HybridProfilePredictor", "check_inputs", "check_windows", "selector_for"]


def check_windows(windows: Any, n: int, needed: bool) -> np.ndarray | None:
    """Validate context windows (N, C, T) for a window-reading classifier; None if not ``needed``."""
    if not needed:
        return None
    if windows is None:
        raise ValueError("the classifier reads the context windows (N, C, T): pass windows=EventSet.windows")
    W = np.asarray(windows, dtype=float)
    if W.ndim != 3 or len(W) != n:
        raise ValueError(f"windows must be (N, C, T) with N = {n}, got shape {W.shape}")
    return W


def selector_for(k_selection: Any, clusterer: Any) -> Any:
    """A clone of ``k_selection`` that varies the pipeline's ``clusterer`` when it names none itself.

    A selector's ``clusterer=None`` means "the pipeline's": K is chosen on the clusters the
    pipeline will use (DTW k-means K from DTW k-means clusterings, ...). A selector that needs a
    likelihood (``needs_bic = True``, the BIC rule) keeps its own default if the pipeline's clusterer
    has no ``bic``.
    """
    ks = clone(k_selection)
    params = ks.get_params(deep=False)
    if "clusterer" in params and params["clusterer"] is None and (
            hasattr(clusterer, "bic") or not getattr(ks, "needs_bic", False)):
        ks.set_params(clusterer=clone(clusterer))
    return ks


class HybridProfilePredictor(PredictiveDistributionMixin, BaseProfilePredictor):
    """CoP-ACC: clusterer + K selection + classifier + residual decoder (see module docstring).

    Parameters
    ----------
    clusterer : estimator
        ``fit(A)`` -> ``labels_``, ``centroids_``; must accept ``n_clusters``.
    k_selection : object
        ``select(A) -> K``.
    classifier : classifier
        Any scikit-learn classifier (on the contexts, or on the windows if it declares so).
    decoder : estimator
        ``fit(X, R, labels=...)`` / ``predict(X, labels=...)``.
    train_labels : {"true", "predicted"}
        Labels the decoder is trained with.
    prediction : {"hard", "soft"}
        ``hard``: centroid + residual of the classifier's label (the paper); ``soft``: the mixture of
        every cluster's centroid + residual weighted by the classifier's probabilities.

    Notes
    -----
    **Residual spread of the predictive distribution.** Component k of ``predict_dist`` has the
    per-point standard deviation ``resid_std_[k]``: with ``R = a − a*`` the training residuals of the
    n_k events the decoder is trained on with label k,
    ``resid_std_[k, l]² = (1 + 1/n_k) Σ_i R_il² / (n_k − 1)`` — the predictive variance of a new member
    of cluster k around a centroid estimated from n_k members (the centroid-only model's error, with
    the usual small-sample corrections). It ignores what the decoder explains, so it is
    *conservative* (too wide by what the decoder gains, e.g. a decoder/centroid MSE ratio of 0.8 makes
    it ~10 % too wide). The alternatives were worse: the spread of R around the decoder's in-sample fit
    is optimistic for a CNN that fits its training residuals closely, and out-of-fold decoder residuals
    cost extra decoder fits (the CNN fit dominates ``fit`` and stays one fit). A cluster with fewer than
    two such events takes the pooled spread of all residuals, ``Σ_i R_il² / (N − K)``.

    Attributes
    ----------
    resid_std_ : ndarray of shape (K, L)
        Per-cluster, per-point residual spread of ``predict_dist`` (m/s²; see Notes).
    """

    _tags: ClassVar[dict[str, Any]] = {"family": "hybrid", "onnx": True}

    @classmethod
    def get_test_params(cls) -> dict[str, Any]:
        """A tiny hybrid for checks: Ward, K = 2, a decision tree, centroids only."""
        from sklearn.tree import DecisionTreeClassifier

        from copacc.zoo.clustering import AgglomerativeClusterer
        from copacc.zoo.decoders import CentroidDecoder
        from copacc.zoo.k_selection import FixedK
        return {"clusterer": AgglomerativeClusterer(), "k_selection": FixedK(2),
                "classifier": DecisionTreeClassifier(random_state=0), "decoder": CentroidDecoder()}

    def __init__(self, clusterer: object, k_selection: object, classifier: object, decoder: object,
                 train_labels: str = "true", prediction: str = "hard") -> None:
        self.clusterer = clusterer
        self.k_selection = k_selection
        self.classifier = classifier
        self.decoder = decoder
        self.train_labels = train_labels
        self.prediction = prediction

    @property
    def uses_windows(self) -> bool:
        """Whether the classifier reads the context windows instead of the features."""
        return input_kind(self.classifier) == "windows"

    def _clf_input(self, X: np.ndarray, windows: Any) -> np.ndarray:
        W = check_windows(windows, len(X), self.uses_windows)
        return X if W is None else W

    def fit(self, X: Any, y: Any, clusters: tuple[np.ndarray, np.ndarray] | None = None,
            windows: Any = None) -> HybridProfilePredictor:
        """Fit on contexts ``X`` (N, F) and profiles ``y`` = A (N, L).

        ``clusters=(labels, centroids)`` skips the clustering and uses given ones (the protocol's
        ``cluster_scope: all`` option, which clusters all events before splitting). ``windows``
        (N, C, T) are needed if the classifier reads them.
        """
        return super().fit(X, y, clusters=clusters, windows=windows)

    def _fit(self, X: np.ndarray, A: np.ndarray, clusters: tuple[np.ndarray, np.ndarray] | None = None,
             windows: Any = None) -> HybridProfilePredictor:
        self.timings_ = {}
        t = time.perf_counter()
        if self.train_labels not in ("true", "predicted"):
            raise ValueError(f"train_labels = {self.train_labels!r} is invalid: expected 'true' or 'predicted'")
        if self.prediction not in ("hard", "soft"):
            raise ValueError(f"prediction = {self.prediction!r} is invalid: expected 'hard' or 'soft'")
        Xc = self._clf_input(X, windows)
        if clusters is None:
            self.k_selection_ = selector_for(self.k_selection, self.clusterer)
            self.k_ = int(self.k_selection_.select(A))
            self.clusterer_ = clone(self.clusterer).set_params(n_clusters=self.k_).fit(A)
            y, self.centroids_ = self.clusterer_.labels_, self.clusterer_.centroids_
        else:
            y, self.centroids_ = np.asarray(clusters[0], int), np.asarray(clusters[1], float)
            self.k_ = len(self.centroids_)
            self.clusterer_ = None
            self.k_selection_ = None
        self.labels_ = y
        self.timings_["clustering_s"] = time.perf_counter() - t
        counts = np.bincount(y, minlength=self.k_)
        if (counts < 2).any():
            raise ValueError(f"cluster(s) {np.flatnonzero(counts < 2).tolist()} have fewer than 2 members "
                             f"(sizes {counts.tolist()}); choose a smaller K (k_selection)")
        t = time.perf_counter()
        self.classifier_ = clone(self.classifier).fit(Xc, y)
        self.timings_["classifier_s"] = time.perf_counter() - t
        t = time.perf_counter()
        if self.train_labels == "predicted":
            cv = StratifiedKFold(n_splits=int(min(5, counts.min())), shuffle=True, random_state=0)
            dec_labels = np.asarray(cross_val_predict(clone(self.classifier), Xc, y, cv=cv), int)
            # a cluster the out-of-fold classifier never predicts would be unknown to the decoder,
            # which must still decode it (oracle labels, or a test event the classifier puts there):
            # its own events keep their true label
            for m in sorted(set(range(self.k_)) - set(dec_labels.tolist())):
                dec_labels[y == m] = m
        else:
            dec_labels = y
        # residual against the centroid of the label the decoder is conditioned on, so that
        # centroid + residual adds up to the profile in both modes
        R = A - self.centroids_[dec_labels]                       # (N, L)
        self.decoder_ = clone(self.decoder).fit(X, R, labels=dec_labels)
        self.timings_["decoder_s"] = time.perf_counter() - t
        self.resid_std_ = _residual_spread(R, dec_labels, self.k_)  # (K, L)
        return self

    def _predict_dist(self, X: np.ndarray, windows: Any = None, labels: Any = None) -> ProfileDistribution:
        """The mixture over the classifier's clusters; with ``labels`` (M,) (e.g. oracle ones) one
        component per event, at its label."""
        check_is_fitted(self, "resid_std_")
        M = len(X)
        if labels is not None:
            lab = np.asarray(labels, int)
            if lab.shape != (M,) or lab.min(initial=0) < 0 or lab.max(initial=0) >= self.k_:
                raise ValueError(f"labels must be (N,) = ({M},) integers in [0, {self.k_ - 1}]")
            means = self.centroids_[lab] + np.asarray(self.decoder_.predict(X, labels=lab)).reshape(M, -1)
            return ProfileDistribution(np.ones((M, 1)), means[:, None, :], self.resid_std_[lab][:, None, :])
        P = np.asarray(self.classifier_.predict_proba(self._clf_input(X, windows)), float)   # (M, K') over classes_
        classes = np.asarray(self.classifier_.classes_, int)
        means = np.empty((M, len(classes), self.centroids_.shape[1]))                         # (M, K', L)
        for j, k in enumerate(classes):
            means[:, j] = self.centroids_[k] + np.asarray(
                self.decoder_.predict(X, labels=np.full(M, k))).reshape(M, -1)
        stds = np.broadcast_to(self.resid_std_[classes][None], means.shape)                 # (M, K', L)
        return ProfileDistribution(P, means, stds)

    def predict_labels(self, X: Any, windows: Any = None) -> np.ndarray:
        """The classifier's cluster labels (N,)."""
        check_is_fitted(self, "classifier_")
        X, _ = check_inputs(X, n_features=self.n_features_in_, estimator=self)
        return np.asarray(self.classifier_.predict(self._clf_input(X, windows)), int)

    def predict_cluster_proba(self, X: Any, windows: Any = None) -> np.ndarray:
        """Cluster probabilities (N, K)."""
        check_is_fitted(self, "classifier_")
        X, _ = check_inputs(X, n_features=self.n_features_in_, estimator=self)
        return self.classifier_.predict_proba(self._clf_input(X, windows))

    def predict_with_labels(self, X: Any, labels: Any) -> np.ndarray:
        """Centroid of ``labels`` plus the decoded residual (N, L) — e.g. with oracle labels."""
        check_is_fitted(self, "decoder_")
        X, _ = check_inputs(X, n_features=self.n_features_in_, estimator=self)
        labels = np.asarray(labels, int)
        if labels.shape != (len(X),) or labels.min(initial=0) < 0 or labels.max(initial=0) >= self.k_:
            raise ValueError(f"labels must be (N,) = ({len(X)},) integers in [0, {self.k_ - 1}]")
        out = self.centroids_[labels] + np.asarray(self.decoder_.predict(X, labels=labels)).reshape(len(X), -1)
        return out[:, 0] if getattr(self, "_target_1d", False) else out

    def predict_centroid(self, X: Any, windows: Any = None) -> np.ndarray:
        """The centroid-only baseline: ``a*_{ŷ}`` (N, L)."""
        return self.centroids_[self.predict_labels(X, windows)]

    def _predict(self, X: np.ndarray, windows: Any = None) -> np.ndarray:
        Xc = self._clf_input(X, windows)
        if self.prediction == "soft":
            P = np.asarray(self.classifier_.predict_proba(Xc), float)            # (M, K') over classes_
            out = np.zeros((len(X), self.centroids_.shape[1]))
            for j, k in enumerate(np.asarray(self.classifier_.classes_, int)):
                lab = np.full(len(X), k)
                out += P[:, j:j + 1] * (self.centroids_[k]
                                        + np.asarray(self.decoder_.predict(X, labels=lab)).reshape(len(X), -1))
            return out                                                          # (M, L)
        lab = np.asarray(self.classifier_.predict(Xc), int)
        return self.centroids_[lab] + np.asarray(self.decoder_.predict(X, labels=lab)).reshape(len(X), -1)


def _residual_spread(R: np.ndarray, labels: np.ndarray, k: int) -> np.ndarray:
    """Per-cluster, per-point predictive spread of a new member around its centroid (K, L), m/s²:
    ``sqrt((1 + 1/n_k) Σ_i R_il² / (n_k − 1))`` over the n_k residuals of label k; the pooled
    ``sqrt(Σ_i R_il² / (N − K))`` for a label with fewer than two (see HybridProfilePredictor's Notes).

    Examples
    --------
    >>> R = np.array([[1.0], [-1.0], [2.0], [-2.0]])
    >>> _residual_spread(R, np.array([0, 0, 1, 1]), 2).round(4).tolist()    # sqrt(1.5 * 2), sqrt(1.5 * 8)
    [[1.7321], [3.4641]]
    """
    N, L = R.shape
    pooled = np.sqrt((R ** 2).sum(axis=0) / max(N - k, 1))       # (L,)
    out = np.tile(pooled, (k, 1))                                # (K, L)
    for m in range(k):
        Rm = R[labels == m]
        n = len(Rm)
        if n >= 2:
            out[m] = np.sqrt((1.0 + 1.0 / n) * (Rm ** 2).sum(axis=0) / (n - 1))
    return np.maximum(out, 1e-9)
