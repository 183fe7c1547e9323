"""Every config group composes and instantiates; every channel map loads."""

from __future__ import annotations

from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from copacc.data.build import BuildConfig
from copacc.data.ingest.channel_map import ChannelMap, load_channel_map
from tests.conftest import ROOT


def test_build_group_instantiates_to_the_defaults() -> None:
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="config")
    b = instantiate(cfg.build)
    assert isinstance(b, BuildConfig)
    assert b == BuildConfig()


@pytest.mark.parametrize("path", sorted((ROOT / "conf" / "data" / "channels").glob("*.yaml")), ids=lambda p: p.stem)
def test_channel_maps_load(path: Path) -> None:
    cm = load_channel_map(path)
    assert isinstance(cm, ChannelMap) and cm.entries_
    import yaml
    via_hydra = instantiate(yaml.safe_load(path.read_text()))
    assert via_hydra.sources == cm.sources


@pytest.mark.parametrize("group", ["validate", "closed_loop"])
def test_task_groups_hold_exactly_the_settings_and_their_defaults(group: str) -> None:
    import dataclasses

    import yaml

    from copacc.evaluate.closed_loop import ClosedLoopConfig
    from copacc.evaluate.counterfactual import ValidationConfig
    cls = {"validate": ValidationConfig, "closed_loop": ClosedLoopConfig}[group]
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="config")
    assert instantiate(cfg[group]) == cls()          # the file's values are the code's defaults
    keys = set(yaml.safe_load((ROOT / "conf" / group / "default.yaml").read_text())) - {"_target_", "_convert_"}
    assert keys == {f.name for f in dataclasses.fields(cls)}
