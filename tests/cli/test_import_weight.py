"""What importing a command pulls in: the entry points stay light, the heavy stacks load where used.

``python -m copacc.cli.train --help``, Hydra's composition and a config error all happen before a
model exists; torch, SHAP, MLflow and scikit-learn (seconds of imports between them) are loaded by the
code that uses them (issue 28: warm starts). Each check runs in a fresh interpreter, as a user's
command does.
"""

from __future__ import annotations

import json
import pkgutil
import subprocess
import sys

import pytest

import copacc.cli

# never needed to import an entry point: each is loaded by the stage that uses it
HEAVY = ("torch", "shap", "sktime", "onnx", "onnxruntime", "skl2onnx", "tslearn", "numba", "dask", "distributed")
# also not needed by the training command until the run starts
TRAIN_HEAVY = HEAVY + ("mlflow", "sklearn", "scipy", "matplotlib", "pandas", "pyarrow", "optuna")

COMMANDS = sorted(m.name for m in pkgutil.iter_modules(copacc.cli.__path__) if not m.name.startswith("_"))


def loaded_after_import(module: str, candidates: tuple[str, ...]) -> list[str]:
    """The top-level packages of ``candidates`` that ``import module`` loads in a fresh interpreter."""
    code = (f"import json, sys; import {module}; "
            f"print(json.dumps(sorted(p for p in {list(candidates)!r} if p in sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, f"import {module} failed:\n{out.stderr[-2000:]}"
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_commands_are_found():
    assert {"train", "twin", "predict", "fleet", "leaderboard"} <= set(COMMANDS)


def test_import_of_the_training_command_loads_no_heavy_package():
    assert loaded_after_import("copacc.cli.train", TRAIN_HEAVY) == []


@pytest.mark.parametrize("command", COMMANDS)
def test_import_of_a_command_loads_no_model_stack(command):
    assert loaded_after_import(f"copacc.cli.{command}", HEAVY) == []
