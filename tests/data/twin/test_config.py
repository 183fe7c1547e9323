"""Twin configuration: defaults, validation messages, and the YAML exposing every parameter."""

from __future__ import annotations

import dataclasses

import pytest
import yaml
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from copacc.data.twin.config import AccConfig, LoggerConfig, TripConfig, TwinConfig, TwinConfigError
from tests.conftest import ROOT


def test_default_matches_the_paper_structure() -> None:
    cfg = TwinConfig()
    assert {t.type for t in cfg.trips.values()} == {"forced_acc", "manual", "shared"}
    assert sum(t.n_events for t in cfg.trips.values()) == 223


@pytest.mark.parametrize("build, key, expected", [
    (lambda: TwinConfig(acc=AccConfig(time_gap_s=-1.0)), "twin.acc.time_gap_s", "0.5 <= value <= 4.0"),
    (lambda: TwinConfig(trips={"a": TripConfig("manual", 0)}), "twin.trips.a.n_events", "1 <= value"),
    (lambda: TwinConfig(logger=LoggerConfig(rates_hz={**LoggerConfig().rates_hz, "radar": 0.0})),
     "twin.logger.rates_hz.radar", "0 < value <= 100"),
    (lambda: TwinConfig(trips={"a": TripConfig("autopilot", 5)}), "twin.trips.a.type", "forced_acc"),
    (lambda: TwinConfig(logger=LoggerConfig(noise={"speedo": 0.1})), "twin.logger.noise.speedo", "canonical"),
    (lambda: TwinConfig(n_drivers=0), "twin.n_drivers", "1 <= value"),
])
def test_impossible_config_names_key_and_range(build, key: str, expected: str) -> None:
    with pytest.raises(TwinConfigError) as err:
        build()
    msg = str(err.value)
    assert msg.startswith(key + " = "), msg
    assert expected in msg, msg


def _keys(d: dict, prefix: str = "") -> set[str]:
    out = set()
    for k, v in d.items():
        if k.startswith("_"):
            continue
        if isinstance(v, dict) and k not in ("profile_amplitude_mps2", "profile_peak_time_s", "profile_sustain", "rates_hz", "noise"):
            if k == "trips":
                out.add(prefix + k)
                continue
            out |= _keys(v, f"{prefix}{k}.")
        else:
            out.add(prefix + k)
    return out


def test_yaml_exposes_every_parameter_with_the_defaults() -> None:
    y = yaml.safe_load((ROOT / "conf" / "data" / "twin.yaml").read_text())["twin"]
    d = TwinConfig().to_dict()
    assert _keys(y) == _keys(d)
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="twin")
    built = instantiate(cfg.twin)
    assert isinstance(built, TwinConfig)
    assert dataclasses.asdict(built) == d


def test_command_line_overrides_reach_the_twin() -> None:
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="twin", overrides=["seed=3", "twin.driver.desired_speed_offset_kmh=15"])
    built = instantiate(cfg.twin)
    assert cfg.seed == 3
    assert built.driver.desired_speed_offset_kmh == 15


def _declared() -> list[tuple[str, str, object, tuple]]:
    """(section, field, config class, (kind, lo, hi, unit, lo_open)) of every range declared with a field."""
    out = []
    for section in dataclasses.fields(TwinConfig):
        cls = section.type if isinstance(section.type, type) else type(getattr(TwinConfig(), section.name))
        if not dataclasses.is_dataclass(cls):
            continue
        for f in dataclasses.fields(cls):
            if "check" in f.metadata:
                out.append((section.name, f.name, cls, f.metadata["check"]))
    return out


def test_every_declared_range_is_enforced_with_its_key() -> None:
    """A value just outside each declared range (and one inside) — the declaration is not decoration."""
    declared = _declared()
    assert len(declared) > 100
    for section, name, cls, (kind, lo, hi, _unit, _lo_open) in declared:
        bad = (hi + 1.0) if hi is not None else (lo - 1.0)
        value = [lo, bad] if kind == "pair" else bad
        with pytest.raises(TwinConfigError, match=rf"twin\.{section}\.{name}(\[1\])? = "):
            TwinConfig(**{section: cls(**{name: value})})
