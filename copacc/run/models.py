"""Models by config name, for the tasks that fit several (validation, closed loop).

:func:`model_config` composes ``conf/model/<name>.yaml`` exactly as ``model=<name>`` would (its
defaults list and ``${seed}`` resolved), inside a running Hydra app or outside one (a notebook, a
test); :func:`fit_predictor` fits an unfitted ProfilePredictor on the rows ``rows`` of an EventSet,
handing the context windows to the models that take them.

Examples
--------
>>> type(instantiate_model("ridge", seed=0)).__name__
'RidgeProfile'
"""

from __future__ import annotations

from typing import Any

import numpy as np
from omegaconf import DictConfig

__all__ = ["model_config", "instantiate_model", "model_label", "fit_predictor", "predict_rows"]


def model_config(name: str, seed: int) -> DictConfig:
    """The ``model`` node of the root config under ``model=<name>`` and ``seed=<seed>``."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.errors import HydraException

    from copacc.paths import CONF_DIR
    overrides = [f"model={name}", f"seed={int(seed)}"]
    try:
        if GlobalHydra.instance().is_initialized():
            return compose("train", overrides=overrides).model
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            return compose("train", overrides=overrides).model
    except HydraException as err:   # MissingConfigException and friends
        raise ValueError(f"model {name!r}: no such model config (conf/model/{name}.yaml): {err}") from None


def instantiate_model(name: str, seed: int) -> Any:
    """An unfitted ProfilePredictor of config ``name``."""
    from hydra.utils import instantiate
    return instantiate(model_config(name, seed))


def model_label(cfg: DictConfig) -> str:
    """The name of ``cfg.model``: its Hydra choice inside an app, else the zoo config of its class
    (:mod:`copacc.zoo.registry`), else its class name."""
    try:
        from hydra.core.hydra_config import HydraConfig
        choice = HydraConfig.get().runtime.choices.get("model")
        if choice:
            return str(choice)
    except ValueError:      # no Hydra app is running: the zoo's config of that class, if unique
        pass
    from copacc.zoo.registry import components
    target = str(cfg.model._target_)
    names = [c.name for c in components("predictor") if c.target == target]
    return names[0] if len(names) == 1 else target.rsplit(".", 1)[-1]


def fit_predictor(model: Any, es: Any, rows: np.ndarray) -> Any:
    """Fit ``model`` on the events ``rows`` of ``es`` (windows where the model takes them)."""
    from copacc.zoo.base import needs_windows
    kw = {"windows": es.windows[rows]} if needs_windows(model) else {}
    return model.fit(es.contexts[rows], es.profiles[rows], **kw)


def predict_rows(model: Any, es: Any, rows: np.ndarray) -> np.ndarray:
    """The fitted ``model``'s profiles ``(len(rows), L)`` for the events ``rows`` of ``es``."""
    from copacc.zoo.base import needs_windows
    kw = {"windows": es.windows[rows]} if needs_windows(model) else {}
    return np.asarray(model.predict(es.contexts[rows], **kw), float)
