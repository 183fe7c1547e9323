"""What makes two runs the same experiment: the configuration that matters, its label, the run key.

* :data:`COSMETIC_KEYS` — root config keys that change how a run looks or where it writes, never
  its numbers (``progress``, ``n_jobs``, ``experiment_name``, folders, ``force`` / ``reuse``, the
  search node, ...). They are left out of every identity below, so ``progress=false`` never splits
  a configuration.
* :func:`config_id` — a hash of the resolved configuration without the cosmetic keys *and without
  the seed* (``${seed}`` interpolations resolve to a placeholder): the runs of one configuration
  over several seeds share it, and the leaderboard groups by it.
* :func:`run_key` — ``config_id`` + seed + the EventSet fingerprint + a digest of copacc's source
  code: two runs with the same key would compute the same numbers, so a rerun of an identical sweep
  reuses the finished run instead of training again (``reuse=false`` forces a new one).
* :func:`config_label` — a readable name from the Hydra choices and overrides
  (``"paper · decoder=ridge"``); run names add the seed.
* :func:`new_sweep_id` (from :mod:`copacc.resolvers`) — the identity of one multirun sweep, drawn once
  per process by the resolver ``${copacc.sweep_id:}``. The root config's ``sweep_id`` and the sweep
  folder's name carry it: two sweeps started in the same second get two folders, and a job joins only
  the parent run of its own sweep (:mod:`copacc.run.sweep`).

Examples
--------
>>> from omegaconf import OmegaConf
>>> a = OmegaConf.create({"seed": 0, "progress": True, "model": {"random_state": "${seed}", "alpha": 1.0}})
>>> b = OmegaConf.create({"seed": 7, "progress": False, "model": {"random_state": "${seed}", "alpha": 1.0}})
>>> config_id(a) == config_id(b), config_id(a) == config_id(OmegaConf.merge(a, {"model": {"alpha": 2.0}}))
(True, False)
>>> config_label({"model": "hybrid", "experiment": "paper"}, ["experiment=paper", "model/decoder=ridge", "seed=1",
...                                                              "progress=false"])
'paper · decoder=ridge'
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence

from omegaconf import DictConfig, OmegaConf

from copacc.resolvers import new_sweep_id, register_resolvers

__all__ = ["COSMETIC_KEYS", "config_id", "config_label", "run_key", "code_digest", "run_name", "new_sweep_id",
           "register_resolvers",
           "TAG_CONFIG_ID", "TAG_CONFIG_LABEL", "TAG_RUN_KEY", "TAG_CODE"]

#: root config keys that never change a run's numbers
COSMETIC_KEYS: tuple[str, ...] = (
    "progress", "n_jobs", "experiment_name", "cache_dir", "out_dir", "eventset_out", "force", "reuse",
    "detect_out", "n_figures", "n_examples", "hparams_search", "hydra", "register", "sweep_id", "predict",
    "engine",         # where and how tasks run (local cluster or serial, workers, retries), never what they compute
)
TAG_CONFIG_ID = "config_id"
TAG_CONFIG_LABEL = "config_label"
TAG_RUN_KEY = "run_key"
TAG_CODE = "code_digest"
_SEED_PLACEHOLDER = -987654321


def _sha(obj: object) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:16]


def config_id(cfg: DictConfig) -> str:
    """Hash of the resolved configuration without :data:`COSMETIC_KEYS` and without the seed."""
    c = OmegaConf.create(OmegaConf.to_container(cfg, resolve=False))
    if "seed" in c:
        c.seed = _SEED_PLACEHOLDER
    plain = OmegaConf.to_container(c, resolve=True)
    return _sha({k: v for k, v in plain.items() if k not in COSMETIC_KEYS and k != "seed"})


def code_digest() -> str:
    """Digest of every source file of the installed copacc (:mod:`copacc.data.provenance`)."""
    from copacc.data.provenance import source_digest
    return source_digest(("",))


def run_key(config: str, seed: int, data_fingerprint: str, code: str) -> str:
    """The identity of a run's numbers: configuration, seed, data and code."""
    return _sha({"config": config, "seed": int(seed), "data": data_fingerprint, "code": code})


def config_label(choices: Mapping[str, str | None], overrides: Sequence[str]) -> str:
    """A readable configuration name: the experiment (else the model choice) and the other overrides.

    Overrides of the seed and of cosmetic keys are left out; ``model/<slot>=x`` and ``model.<key>=x``
    are shortened to ``<slot>=x`` / ``<key>=x``.
    """
    exp = None
    parts: list[str] = []
    for o in overrides:
        key, _, val = o.lstrip("+~").partition("=")
        root = key.split(".")[0].split("/")[0]
        if key == "seed" or root in COSMETIC_KEYS:
            continue
        if key == "experiment":
            exp = val
            continue
        if key == "model":
            continue
        short = key.removeprefix("model/").removeprefix("model.")
        parts.append(f"{short}={val}")
    head = exp or str(choices.get("experiment") or choices.get("model") or "defaults")
    return " · ".join([head, *sorted(parts)])


def run_name(label: str, seed: int) -> str:
    """``"<label> · seed <seed>"``."""
    return f"{label} · seed {seed}"
