"""The zoo registry agrees with the config files; every component and experiment file composes and
instantiates; every component fits and predicts inside a pipeline on a small EventSet."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from copacc.zoo.registry import REGISTRY, Component, components, config_path, get
from tests.conftest import ROOT

CONF = ROOT / "conf"


def _compose(overrides: list[str]):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="train", overrides=overrides)


def _override(c: Component) -> list[str]:
    return [f"model={c.name}"] if c.slot == "predictor" else ["model=hybrid", f"model/{c.slot}={c.name}"]


def test_registry_matches_the_config_files() -> None:
    on_disk = {("predictor", p.stem) for p in (CONF / "model").glob("*.yaml")}
    on_disk |= {(p.parent.name, p.stem) for p in (CONF / "model").glob("*/*.yaml")}
    assert on_disk == {(c.slot, c.name) for c in REGISTRY}
    for c in REGISTRY:
        target = yaml.safe_load((CONF / config_path(c)).read_text())["_target_"]
        assert target == c.target, c.id
    assert len({c.id for c in REGISTRY}) == len(REGISTRY)


def test_registry_is_built_from_the_classes_tags() -> None:
    from copacc.zoo.tags import class_tags
    for c in REGISTRY:
        tags = class_tags(c.cls)
        assert {k: c.tags[k] for k in ("input", "iterative", "requires", "cost")} == \
            {k: tags[k] for k in ("input", "iterative", "requires", "cost")}, c.id
    assert get("clusterer", "average").build().linkage == "average"       # variants keep their arguments
    assert get("decoder", "cnn1d_soft_dtw").build().loss == "soft_dtw"
    assert {c.name for c in components(paper=True)} == {"ward", "silhouette_stability", "random_forest", "cnn1d",
                                                        "hybrid"}


def test_the_lazy_import_table_names_every_registered_class_where_it_lives() -> None:
    """``copacc.zoo.<Class>`` resolves for every zoo class of the registry, from the module that defines it."""
    import copacc.zoo as zoo
    where = zoo._WHERE
    for c in REGISTRY:
        module, _, name = c.target.rpartition(".")
        if module.startswith("copacc.zoo."):
            assert where.get(name) == module.removeprefix("copacc.zoo."), f"copacc.zoo._WHERE[{name!r}] ({c.id})"
    for name, module in where.items():
        obj = getattr(zoo, name)
        assert not isinstance(obj, type) or obj.__module__ == f"copacc.zoo.{module}", name   # defined there
    assert sorted(zoo.__all__) == sorted(where)


def test_a_misspelt_tag_is_an_error_naming_the_class() -> None:
    from copacc.zoo.tags import class_tags

    class Decoder:
        _tags = {"iterativ": True}

    with pytest.raises(ValueError, match=r"Decoder._tags: unknown tag 'iterativ' \(did you mean 'iterative'\?\)"):
        class_tags(Decoder)
    Decoder._tags = {"cost": "medium"}
    with pytest.raises(ValueError, match=r"tag 'cost' = 'medium', expected one of \['fast', 'slow'\]"):
        class_tags(Decoder)
    Decoder._tags = {"iterative": 1}                       # True, not a number that equals it
    with pytest.raises(ValueError, match="tag 'iterative' = 1"):
        class_tags(Decoder)
    with pytest.raises(ValueError, match="components\\(\\): unknown tag 'papers'"):
        components(papers=True)


def test_registry_queries() -> None:
    assert {c.name for c in components("clusterer", paper=True)} == {"ward"}
    assert {c.name for c in components("classifier", input="windows")} == {"minirocket"}
    assert {c.name for c in components(iterative=True)} >= {"cnn1d", "mlp"}
    with pytest.raises(KeyError, match="registered"):
        get("decoder", "nope")
    with pytest.raises(ValueError, match="slot"):
        components("nope")


@pytest.mark.parametrize("c", REGISTRY, ids=lambda c: c.id)
def test_config_instantiates_to_the_registered_class(c: Component) -> None:
    cfg = _compose(_override(c) + ["seed=3"])
    model = instantiate(cfg.model)
    obj = model if c.slot == "predictor" else getattr(model, c.slot)
    assert isinstance(obj, c.cls)
    if "random_state" in obj.get_params(deep=False):
        assert obj.get_params()["random_state"] == 3          # randomness follows the root seed


EXPERIMENTS = sorted(str(p.relative_to(CONF / "experiment").with_suffix("")) for p in
                     (CONF / "experiment").rglob("*.yaml") if p.parent.name != "best")


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_experiment_file_composes_and_only_overrides(name: str) -> None:
    cfg = _compose([f"experiment={name}"])
    instantiate(cfg.model)
    instantiate(cfg.protocol)
    text = (CONF / "experiment" / f"{name}.yaml").read_text()
    assert text.startswith("# @package _global_") and "_target_" not in text   # override-only


def test_experiment_swaps_reach_the_model() -> None:
    from copacc.zoo.decoders import CentroidDecoder
    from copacc.zoo.probabilistic import GprProfile
    assert isinstance(instantiate(_compose(["experiment=ablation/no_decoder"]).model).decoder, CentroidDecoder)
    assert isinstance(instantiate(_compose(["experiment=baseline/gpr"]).model), GprProfile)
    assert instantiate(_compose(["experiment=ablation/fixed_k4"]).model).k_selection.k == 4
    assert instantiate(_compose(["experiment=ablation/oracle_labels"]).protocol).test_labels == "oracle"


# --- smoke test: every component fits and predicts on a small EventSet -------------------------
@pytest.fixture(scope="module")
def smoke_es(small_es):
    """Every event of the small twin (80): the profiles of all four modes."""
    return small_es[0]


def _pipeline_with(c: Component):
    from sklearn.ensemble import RandomForestClassifier

    from copacc.zoo.clustering import AgglomerativeClusterer
    from copacc.zoo.decoders import CentroidDecoder
    from copacc.zoo.k_selection import FixedK
    from copacc.zoo.pipeline import HybridProfilePredictor
    # K = 2 under a clusterer: on the small twin average linkage isolates one outlier at K = 3 (sizes 19 / 1
    # / 60), which the hybrid refuses (a one-member cluster)
    parts = {"clusterer": AgglomerativeClusterer(), "k_selection": FixedK(2 if c.slot == "clusterer" else 3),
             "classifier": RandomForestClassifier(n_estimators=20, random_state=0), "decoder": CentroidDecoder()}
    parts[c.slot] = c.build()
    return HybridProfilePredictor(**parts)


@pytest.mark.parametrize("c", [c for c in REGISTRY if c.tags["cost"] == "fast"], ids=lambda c: c.id)
def test_component_fits_and_predicts_on_events(c: Component, smoke_es) -> None:
    _smoke(c, smoke_es)


@pytest.mark.slow
@pytest.mark.parametrize("c", [c for c in REGISTRY if c.tags["cost"] == "slow"], ids=lambda c: c.id)
def test_slow_component_fits_and_predicts_on_events(c: Component, smoke_es) -> None:
    _smoke(c, smoke_es)


def _smoke(c: Component, es) -> None:
    """Fit and predict inside a pipeline; the class's tags must agree with what the fit did."""
    from copacc.zoo import monitor
    from copacc.zoo.base import needs_windows
    model = c.build() if c.slot == "predictor" else _pipeline_with(c)
    reads_windows = needs_windows(model)
    assert reads_windows == (c.tags["input"] == "windows"), c.id
    kw = {"windows": es.windows} if reads_windows else {}
    if reads_windows:                       # a windows component cannot be fitted on the features alone
        with pytest.raises((TypeError, ValueError)):
            model.fit(es.contexts, es.profiles)
    epochs: list[int] = []
    with monitor.monitoring(lambda step, value: epochs.append(step)):
        model.fit(es.contexts, es.profiles, **kw)
    assert bool(epochs) == c.tags["iterative"], f"{c.id}: tag iterative={c.tags['iterative']}, epochs reported {len(epochs)}"
    out = model.predict(es.contexts[:7], **({"windows": es.windows[:7]} if kw else {}))
    assert out.shape == (7, es.profiles.shape[1]) and np.isfinite(out).all()
    # predictions stay in a physically plausible range of the training profiles
    lo, hi = es.profiles.min(), es.profiles.max()
    assert (out > lo - 2.0).all() and (out < hi + 2.0).all()
