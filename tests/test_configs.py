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
        cfg = compose(config_name="eventset")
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
        cfg = compose(config_name=group)
    assert instantiate(cfg[group]) == cls()          # the file's values are the code's defaults
    keys = set(yaml.safe_load((ROOT / "conf" / group / "default.yaml").read_text())) - {"_target_", "_convert_"}
    assert keys == {f.name for f in dataclasses.fields(cls)}


@pytest.mark.parametrize(("debug", "n"), [("tiny", (2, 2, 2)), ("small", (10, 60, 50))])
def test_the_debug_settings_shrink_the_twin_and_keep_it_valid(debug: str, n: tuple[int, ...]) -> None:
    """``debug=<name>`` (conf/debug/) composes with the default and the fleet experiment, shrinks the
    twin's trips, writes Parquet only and runs in one quiet process; what it leaves alone stays the default."""
    from copacc.data.twin.config import TwinConfig
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        base = compose(config_name="train")
        for extra in ([], ["experiment=fleet"]):
            cfg = compose(config_name="train", overrides=[*extra, f"debug={debug}"])
            twin = instantiate(cfg.twin)
            assert isinstance(twin, TwinConfig)
            assert tuple(t.n_events for t in twin.trips.values()) == n
            assert list(twin.logger.formats) == ["parquet"] and cfg.n_jobs == 1 and cfg.progress is False
            assert cfg.seed == base.seed and cfg.protocol == base.protocol
            if not extra:
                assert cfg.model == base.model
    assert twin.n_drivers == 100                   # the fleet experiment's own setting survives
