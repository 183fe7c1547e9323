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
'copacc.zoo.decoders'
"""

import re
from importlib import import_module
from typing import Any

#: names that no config targets
_FIXED = {"BaseProfilePredictor": "base", "REGISTRY": "registry", "components": "registry"}
_TARGET = re.compile(r"^_target_:\s*copacc\.zoo\.(\w+)\.(\w+)\s*(?:#.*)?$", re.M)


def _from_configs() -> dict[str, str]:
    """Class name -> module (under ``copacc.zoo``) of each shipped model config's top-level ``_target_``."""
    from copacc.paths import CONF_DIR
    out: dict[str, str] = {}
    for path in sorted((CONF_DIR / "model").rglob("*.yaml")):
        for module, name in _TARGET.findall(path.read_text()):
            out[name] = module
    return out


_WHERE = {**_from_configs(), **_FIXED}

__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(import_module(f"copacc.zoo.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'copacc.zoo' has no attribute {name!r}")
