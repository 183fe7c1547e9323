"""The package works outside the checkout: the wheel ships conf/, writes to the working directory only.

The slow test builds the wheel, installs it with the locked dependencies into a fresh virtual
environment in a temporary folder and runs the console scripts there, from a folder that is not
the checkout.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

from tests.conftest import ROOT


def _pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_the_explicit_package_list_names_every_package_of_the_source_tree() -> None:
    listed = set(_pyproject()["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for top in ("copacc", "hydra_plugins")
             for p in (ROOT / top).rglob("__init__.py") if "__pycache__" not in p.parts}
    assert listed == found | {"copacc.conf", "hydra_plugins"}      # hydra_plugins: a namespace package


def test_the_lock_pins_every_dependency_with_hashes_and_torch_as_its_cpu_build() -> None:
    lock = (ROOT / "requirements.lock").read_text().splitlines()
    pins = [line for line in lock if line and not line.startswith((" ", "#"))]
    versions = {line.split("==")[0].lower(): line.split("==")[1].split()[0] for line in pins}
    assert len(pins) == len(versions) > 100
    assert all(line.rstrip().endswith("\\") for line in pins), "every pin is followed by its hashes"
    assert sum(line.strip().startswith("--hash=sha256:") for line in lock) >= len(pins)
    assert versions["torch"].endswith("+cpu")
    names = {re.split(r"[<>=!~ ;\[]", d, maxsplit=1)[0].lower() for d in _pyproject()["project"]["dependencies"]}
    assert names <= set(versions), names - set(versions)


def _run(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    r = subprocess.run(cmd, capture_output=True, text=True, **kw)
    assert r.returncode == 0, f"{cmd}: rc {r.returncode}\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return r


def _files(d: Path) -> set[str]:
    return {str(p.relative_to(d)) for p in d.rglob("*") if "__pycache__" not in p.parts}


@pytest.mark.slow
def test_the_wheel_installed_in_a_fresh_venv_runs_outside_the_checkout(tmp_path: Path) -> None:
    dist = tmp_path / "dist"
    _run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-build-isolation", str(ROOT),
          "-w", str(dist)], cwd=tmp_path, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    wheel = next(dist.glob("copacc-*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {f"copacc/conf/{p.relative_to(ROOT / 'conf').as_posix()}" for p in (ROOT / "conf").rglob("*.yaml")} <= names
    assert {p.relative_to(ROOT).as_posix() for p in (ROOT / "copacc").rglob("*.py")} <= names
    assert any(n.endswith("licenses/LICENSE") for n in names)

    venv = tmp_path / "venv"
    _run(["make", "-C", str(ROOT), "deps", f"VENV={venv}"], timeout=1800)
    py = venv / "bin" / "python"
    _run([str(py), "-m", "pip", "install", "--quiet", "--no-deps", str(wheel)])
    work = tmp_path / "work"
    work.mkdir()
    env = {k: v for k, v in os.environ.items()                # a user's shell: no copacc, no tracking URI
           if not k.startswith("COPACC_") and k not in ("PYTHONPATH", "MLFLOW_TRACKING_URI")}
    env["COLUMNS"] = "160"
    site = Path(_run([str(py), "-c", "import copacc, pathlib; print(pathlib.Path(copacc.__file__).parent)"],
                     cwd=work, env=env).stdout.strip())
    assert site.is_relative_to(venv) and (site / "conf" / "train.yaml").is_file()
    before = _files(site)

    helped = _run([str(venv / "bin" / "copacc-train"), "--help"], cwd=work, env=env).stdout
    assert "== Config groups" in helped and "experiment=null" in helped and "paper" in helped   # the typed help
    assert "seed=0  (int, >= 0)" in helped                  # the schema, from the plugin in the wheel

    small = ["twin.trips.trip1.n_events=6", "twin.trips.trip2.n_events=30", "twin.trips.trip3.n_events=30",
             "twin.logger.formats=[parquet]", "n_jobs=1", "progress=false"]
    r = _run([str(venv / "bin" / "copacc-train"), "experiment=paper", "model=ridge", *small], cwd=work, env=env,
             timeout=900)
    assert f"sqlite:///{work.resolve()}/mlruns/mlflow.db" in r.stdout.replace("\n", "")
    assert (work / "mlruns" / "mlflow.db").is_file()
    assert list((work / "data" / "cache").glob("twin-*/manifest.json"))
    assert _files(site) == before, "the installed package must not be written to"
