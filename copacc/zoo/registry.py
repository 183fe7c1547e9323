"""The registry of copacc's model zoo: every component with its slot, config name and tags.

One :class:`Component` per config file: ``conf/model/<slot>/<name>.yaml`` for the stages of the
hybrid (slots ``clusterer``, ``k_selection``, ``classifier``, ``decoder``) and ``conf/model/<name>.yaml``
for whole ProfilePredictors (slot ``predictor``: the hybrid and the end-to-end baselines). The
registry is **built, not written**: :func:`build_registry` walks the shipped config files (a zoo
member *is* a config), imports each ``_target_`` and takes its tags and test parameters from the
class (``_tags``, ``get_test_params()``; :mod:`copacc.zoo.tags`). ``paper`` is true for the choice
of ``conf/model/hybrid.yaml``'s defaults list in each slot (and for the hybrid itself). A component's
check parameters are the class's test parameters; where several configs share one class, plus each
config's string-valued arguments (its variant: ``linkage``, ``metric``, ``loss``), so that
``average`` and ``ward`` are checked as what they are. The registry drives the tests (scikit-learn's estimator checks, a fit/predict smoke test of
every component, a test that each class's tags agree with its behaviour) and the speed benchmark.

Tags
----
``paper``
    The component is the paper's choice for its slot.
``input``, ``iterative``, ``requires``, ``cost``, ``family``, ``predict_dist``, ``onnx``
    From the class: see :mod:`copacc.zoo.tags` (``family`` on predictors only, ``onnx`` on
    classifiers, decoders and predictors).

Examples
--------
>>> [c.name for c in components("k_selection")]
['best_silhouette', 'bic', 'fixed', 'gap', 'silhouette_stability']
>>> get("predictor", "hybrid").tags["paper"], get("clusterer", "average").build().linkage
(True, 'average')
>>> sorted({c.slot for c in REGISTRY})
['classifier', 'clusterer', 'decoder', 'k_selection', 'predictor']
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import import_module
from pathlib import Path
from typing import Any

__all__ = ["Component", "REGISTRY", "SLOTS", "build_registry", "components", "get", "config_path", "registry_tags"]

SLOTS = ("clusterer", "k_selection", "classifier", "decoder", "predictor")


@dataclass(frozen=True)
class Component:
    """A zoo member: config ``name`` in ``slot``, its class ``target`` (dotted path) and ``tags``.

    ``check_params`` are small constructor arguments (a dict, or a callable returning one, for
    nested estimators) for fast estimator checks and smoke tests.
    """

    name: str
    slot: str
    target: str
    tags: Mapping[str, Any] = field(default_factory=dict)
    check_params: Mapping[str, Any] | Callable[[], Mapping[str, Any]] = field(default_factory=dict)

    @property
    def cls(self) -> type:
        """The component's class (imports its module)."""
        module, _, name = self.target.rpartition(".")
        return getattr(import_module(module), name)

    def build(self, **params: Any) -> Any:
        """An instance with the check parameters, updated by ``params``."""
        base = self.check_params() if callable(self.check_params) else dict(self.check_params)
        return self.cls(**{**base, **params})

    @property
    def id(self) -> str:
        return f"{self.slot}/{self.name}"


def _variant_args(cfg: Mapping[str, Any], cls: type) -> dict[str, Any]:
    """The config's string-valued constructor arguments (not interpolations): what makes it a variant."""
    import inspect
    accepted = set(inspect.signature(cls.__init__).parameters)
    return {k: v for k, v in cfg.items() if k in accepted and isinstance(v, str) and "${" not in v}


def build_registry(conf_dir: Path | None = None) -> tuple[Component, ...]:
    """One :class:`Component` per ``conf/model`` file, tags and test parameters from its class."""
    import yaml

    from copacc.paths import CONF_DIR
    from copacc.zoo.tags import class_tags, test_params
    model_dir = Path(conf_dir or CONF_DIR) / "model"
    hybrid = yaml.safe_load((model_dir / "hybrid.yaml").read_text())
    paper = {slot: name for d in hybrid.get("defaults", []) if isinstance(d, dict) for slot, name in d.items()}
    paper["predictor"] = "hybrid"
    files = [("predictor", p) for p in sorted(model_dir.glob("*.yaml"))]
    files += [(p.parent.name, p) for p in sorted(model_dir.glob("*/*.yaml"))]
    out = []
    for slot, path in files:
        cfg = yaml.safe_load(path.read_text()) or {}
        target = cfg["_target_"]
        module, _, name = target.rpartition(".")
        cls = getattr(import_module(module), name)
        tags = {"paper": paper.get(slot) == path.stem, **class_tags(cls)}
        if slot != "predictor":
            tags.pop("family")
        if slot in ("clusterer", "k_selection"):     # not in the exported graph (its centroids are)
            tags.pop("onnx")
        out.append(Component(path.stem, slot, target, tags, {"__cfg__": cfg, **test_params(cls)}))
    shared = {t for t in (c.target for c in out) if sum(c.target == t for c in out) > 1}
    done = []
    for c in out:               # configs sharing a class are told apart by their string arguments
        params = dict(c.check_params)
        cfg = params.pop("__cfg__")
        variant = _variant_args(cfg, c.cls) if c.target in shared else {}
        done.append(Component(c.name, c.slot, c.target, c.tags, {**variant, **params}))
    return tuple(sorted(done, key=lambda c: (SLOTS.index(c.slot), c.name)))


REGISTRY: tuple[Component, ...] = build_registry()


def registry_tags() -> dict[str, tuple[Any, ...]]:
    """The tags a component carries: ``paper`` and the class tags of :data:`copacc.zoo.tags.TAG_VALUES`."""
    from copacc.zoo.tags import TAG_VALUES
    return {"paper": (False, True), **TAG_VALUES}


def components(slot: str | None = None, **tags: Any) -> list[Component]:
    """Registered components of ``slot`` (all slots if None) whose tags equal ``tags`` (a tag or value
    outside the vocabulary is an error, not an empty list)."""
    from copacc.zoo.tags import check_tags
    if slot is not None and slot not in SLOTS:
        raise ValueError(f"slot = {slot!r} is invalid: expected one of {SLOTS}")
    check_tags(tags, "components()", registry_tags())
    return [c for c in REGISTRY if (slot is None or c.slot == slot)
            and all(c.tags.get(k) == v for k, v in tags.items())]


def get(slot: str, name: str) -> Component:
    """The component ``name`` of ``slot``; a clear error listing the names otherwise."""
    for c in components(slot):
        if c.name == name:
            return c
    raise KeyError(f"no {slot} named {name!r} in the zoo; registered: {[c.name for c in components(slot)]}")


def config_path(c: Component) -> str:
    """The component's config file relative to ``conf/``."""
    return f"model/{c.name}.yaml" if c.slot == "predictor" else f"model/{c.slot}/{c.name}.yaml"
