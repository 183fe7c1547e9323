"""copacc's model zoo: clusterers, K selectors, classifiers, residual decoders and ProfilePredictors.

:mod:`copacc.zoo.registry` lists every component with its slot, config name and tags. Names are
imported on first access, so ``import copacc.zoo.clustering`` does not import torch, tslearn or sktime.

``copacc.zoo.<Class>`` resolves for every zoo class a shipped config targets (``conf/model/**.yaml``:
the table is read from the configs' ``_target_`` lines, so a new component needs no line here), plus
the base class and the registry.

Examples
--------
>>> import copacc.zoo as zoo
>>> zoo._WHERE["AgglomerativeClusterer"], zoo._WHERE["REGISTRY"]
('clustering', 'registry')
>>> zoo.Cnn1dDecoder.__module__
'copacc.zoo.cnn_decoder'
"""

from functools import cache
from importlib import import_module
from typing import Any

#: names that no config targets
_FIXED = {"BaseProfilePredictor": "base", "REGISTRY": "registry", "components": "registry"}


@cache
def _where() -> dict[str, str]:
    """Class name -> module (under ``copacc.zoo``) of each shipped model config's top-level ``_target_``,
    plus :data:`_FIXED`. Read on first use, not at import: ``import copacc.zoo.<module>`` (a fleet task
    on a worker) reads no config file."""
    import re

    from copacc.paths import CONF_DIR
    target = re.compile(r"^_target_:\s*copacc\.zoo\.(\w+)\.(\w+)\s*(?:#.*)?$", re.M)
    out: dict[str, str] = {}
    for path in sorted((CONF_DIR / "model").rglob("*.yaml")):
        for module, name in target.findall(path.read_text()):
            out[name] = module
    return {**out, **_FIXED}


def __getattr__(name: str) -> Any:
    if name == "_WHERE":
        return _where()
    if name == "__all__":
        return sorted(_where())
    if name in _where():
        return getattr(import_module(f"copacc.zoo.{_where()[name]}"), name)
    raise AttributeError(f"module 'copacc.zoo' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_where()))
