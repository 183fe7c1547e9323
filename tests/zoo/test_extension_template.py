"""The "add a decoder" example of docs/zoo.md works as written: its class passes scikit-learn's checks,
fits inside the hybrid, its config holds exactly the constructor's arguments, and the exporter refuses it
naming the class (the ONNX gate a new component meets without a line in tests/export)."""

from __future__ import annotations

import inspect
import re
import sys
import types

import numpy as np
import pytest
import yaml
from sklearn.ensemble import RandomForestClassifier
from sklearn.utils.estimator_checks import parametrize_with_checks

from copacc.export.onnx_export import NotExportable, to_onnx
from copacc.zoo.clustering import AgglomerativeClusterer
from copacc.zoo.k_selection import FixedK
from copacc.zoo.pipeline import HybridProfilePredictor
from copacc.zoo.tags import class_tags
from tests.conftest import ROOT

SECTION = (ROOT / "docs" / "zoo.md").read_text().split("**Example: a decoder.**", 1)[1].split("\n## ", 1)[0]
PYTHON = re.search(r"```python\n(.*?)```", SECTION, re.S).group(1)
CONFIG = yaml.safe_load(re.search(r"```yaml\n(.*?)```", SECTION, re.S).group(1))


def _example_class() -> type:
    """The documented class, defined in a module of its own (not under the name its config targets: a
    maintainer trying the template for real has that module on disk, and the registry's class must stay
    the one pickle finds)."""
    target_module, _, cls_name = CONFIG["_target_"].rpartition(".")
    module_name = "docs_zoo_example_" + target_module.rpartition(".")[2]
    mod = types.ModuleType(module_name)
    sys.modules[module_name] = mod
    exec(compile(PYTHON, f"docs/zoo.md:{module_name}", "exec"), mod.__dict__)
    cls = getattr(mod, cls_name)
    cls.__module__ = module_name
    return cls


EXAMPLE = _example_class()


def test_the_config_holds_exactly_the_constructor_arguments() -> None:
    args = set(inspect.signature(EXAMPLE.__init__).parameters) - {"self"}
    assert set(CONFIG) - {"_target_"} == args
    assert EXAMPLE(**{k: v for k, v in CONFIG.items() if k != "_target_"}).get_params() == \
        {k: v for k, v in CONFIG.items() if k != "_target_"}


def test_its_tags_are_in_the_vocabulary_and_it_is_not_exported() -> None:
    tags = class_tags(EXAMPLE)
    assert tags["input"] == "features+labels" and tags["onnx"] is False


@parametrize_with_checks([EXAMPLE(**EXAMPLE.get_test_params())])
def test_scikit_learn_checks(estimator, check) -> None:
    check(estimator)


def test_it_fits_inside_the_hybrid_and_the_exporter_refuses_it_by_name() -> None:
    rng = np.random.default_rng(0)
    X = rng.normal(size=(60, 11))
    tau = np.linspace(0, 1, 30)
    k = (X[:, 0] > 0).astype(int)
    A = np.stack([np.sin(np.pi * tau), 0.5 * tau])[k] * (1 + 0.3 * X[:, 1:2]) + 0.01 * rng.normal(size=(60, 30))
    model = HybridProfilePredictor(AgglomerativeClusterer(), FixedK(2), RandomForestClassifier(20, random_state=0),
                                   EXAMPLE(alpha=1.0)).fit(X, A)
    P = model.predict(X[:5])
    assert P.shape == (5, 30) and np.all(np.isfinite(P))
    # the decoder moved the prediction off the centroids (each cluster's response to the context)
    assert not np.allclose(P, model.predict_centroid(X[:5]))
    with pytest.raises(NotExportable, match=EXAMPLE.__name__):
        to_onnx(model)
