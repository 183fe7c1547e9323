"""One typed root config per command (copacc.app_configs): every root composes onto its schema, no key
lives only in YAML, the hand checks name the key, and ``--help`` is written from the schema."""

from __future__ import annotations

import ast
import dataclasses
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from copacc.app_configs import COMMANDS, ConfigError, check_config, help_text
from tests.conftest import ROOT


def _compose(command: str, overrides: list[str] | None = None):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose(config_name=command, overrides=overrides or [])


def _hydra_main_config_names() -> dict[str, str]:
    """``copacc/cli/<module>.py`` -> the ``config_name`` of its ``@hydra.main``, read from the source."""
    out = {}
    for path in sorted((ROOT / "copacc" / "cli").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "main":
                for kw in node.keywords:
                    if kw.arg == "config_name":
                        out[path.stem] = kw.value.value
    return out


def test_every_hydra_app_has_its_own_root_config_and_schema() -> None:
    names = _hydra_main_config_names()
    assert names and all(app == root for app, root in names.items()), names
    assert set(names) == set(COMMANDS)
    assert not (ROOT / "conf" / "config.yaml").exists()          # no root shared by every command


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_the_root_composes_onto_its_schema_and_holds_only_its_keys(command: str) -> None:
    cfg = _compose(command)
    schema = COMMANDS[command]
    assert OmegaConf.get_type(cfg) is schema
    fields = {f.name: f for f in dataclasses.fields(schema)}
    assert set(cfg) == set(fields)                                  # no key only in YAML, none missing
    for name, f in fields.items():
        if f.metadata.get("group") and name != "hparams_search":      # the search's space: required, no default
            assert cfg[name] is not None, f"{command}: group {name!r} has no default in conf/{command}.yaml"
    check_config(cfg)                                               # the defaults pass their own checks


def test_a_key_means_the_same_in_every_command() -> None:
    """Over the commands that read data (export has its own few keys: its ``out_dir`` is the models folder)."""
    seen: dict[str, tuple] = {}
    for command, schema in COMMANDS.items():
        if command == "export":
            continue
        for f in dataclasses.fields(schema):
            sig = (f.type, {k: v for k, v in f.metadata.items() if k != "help"})
            assert seen.setdefault(f.name, sig) == sig, f"{command}.{f.name}"


def test_commands_only_get_the_groups_they_use() -> None:
    assert "model" not in _compose("twin") and "detector" not in _compose("train")
    assert "engine" in _compose("fleet") and "engine" not in _compose("validate")
    assert set(_compose("twin")) < set(_compose("train")) | {"n_examples", "report", "realism"}


@pytest.mark.parametrize(("cfg", "message"), [
    ({"seed": -1}, "config key 'seed': expected an integer >= 0 (the root seed of numpy's generators), got -1 (int)"),
    ({"seed": True}, "config key 'seed': expected an integer >= 0"),
    ({"n_jobs": "2"}, "config key 'n_jobs': expected an integer >= 1 (worker processes), got '2' (str)"),
    ({"force": "yes"}, "config key 'force': expected true or false, got 'yes' (str)"),
    ({"experiment_name": " "}, "config key 'experiment_name': expected a non-empty MLflow experiment name"),
    ({"eventset": "/no/such/eventset"}, "config key 'eventset': folder /no/such/eventset does not exist"),
    ({"annotations": "/no/such.csv"}, "config key 'annotations': file /no/such.csv does not exist"),
    ({"channels": "/no/map.yaml"}, "config key 'channels': file /no/map.yaml does not exist"),
])
def test_hand_checks_name_the_key_what_was_expected_and_what_came(cfg: dict, message: str) -> None:
    with pytest.raises(ConfigError) as err:
        check_config(OmegaConf.create(cfg))
    assert str(err.value).startswith(message)


def test_a_file_where_a_folder_goes_is_named(tmp_path: Path) -> None:
    f = tmp_path / "a-file"
    f.write_text("x")
    with pytest.raises(ConfigError, match=r"config key 'out_dir': .*a-file is a file, a folder is needed"):
        check_config(OmegaConf.create({"out_dir": str(f)}))
    check_config(OmegaConf.create({"out_dir": str(tmp_path / "new"), "channels": "my_car"}))   # a map by name


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_help_lists_every_key_with_its_default_and_every_group(command: str) -> None:
    text = help_text(command)
    assert text.splitlines()[0].startswith(f"copacc.cli.{command}:")
    cfg = _compose(command)
    for f in dataclasses.fields(COMMANDS[command]):
        if f.metadata.get("group"):
            group = "data" if f.name == "twin" else f.name
            assert f"\n  {group}=" in text, group
        else:
            shown = OmegaConf.to_container(cfg, resolve=False)[f.name]
            shown = "null" if shown is None else str(shown).lower() if isinstance(shown, bool) else shown
            assert f"\n  {f.name}={shown}  (" in text, f.name


def test_help_of_the_app_is_the_schemas() -> None:
    r = subprocess.run([sys.executable, "-m", "copacc.cli.twin", "--help"], capture_output=True, text=True,
                       timeout=120, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-2000:]
    assert help_text("twin") in r.stdout                          # '$' of the resolver came through unescaped
    assert "${oc.env:COPACC_CACHE,data/cache}" in r.stdout and "realism=default" in r.stdout
