"""The ACC's acceleration-reference hook: off by default, and tracked within the limits when given."""

from __future__ import annotations

import numpy as np
import pytest

from copacc.data.twin.config import TwinConfig
from copacc.data.twin.scenario import TRIP_CODES, sample_encounters
from copacc.data.twin.simulate import simulate_batch


class ConstantPolicy:
    """Asks for 1.0 m/s^2 over 6 s from t0; records what it was given."""

    def __init__(self) -> None:
        self.calls: list[dict[str, np.ndarray]] = []

    def __call__(self, context: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        self.calls.append(context)
        m = len(context["speed"])
        return np.full((m, 50), 1.0), np.full(m, 6.0)


def _run(policy=None):
    cfg = TwinConfig()
    enc = sample_encounters(np.full(6, TRIP_CODES["forced_acc"]), cfg, cfg.driver, np.random.default_rng(5))
    return cfg, simulate_batch(enc, cfg, cfg.driver, np.arange(6), policy=policy)


@pytest.mark.slow  # simulates with a policy: the slow suite
def test_reference_policy_drives_the_acc_over_the_passing_phase() -> None:
    cfg, base = _run()
    pol = ConstantPolicy()
    _, res = _run(pol)
    assert sum(len(c["speed"]) for c in pol.calls) == 6          # called once per overtake, at t0
    ctx = pol.calls[0]
    assert ctx["window/speed"].shape[1] == 251                      # [t0 - 5 s, t0] at 50 Hz
    np.testing.assert_allclose(ctx["window/speed"][:, -1], ctx["speed"], atol=0.05)
    dt = cfg.sim.dt_s
    for e in range(6):
        k0 = int(round(res.t0_s[e] / dt))
        seg = slice(k0 + 300, k0 + 550)                             # 3..5.5 s after t0
        req = res.state["acc_accel_request"][seg, e]
        free = res.state["target_valid"][seg, e] == 0
        if free.any():                                              # no target: the reference is tracked
            assert req[free].max() == pytest.approx(1.0, abs=0.02)
        kb = int(round(base.t0_s[e] / dt))
        assert base.state["acc_accel_request"][kb:kb + 600, e].max() <= cfg.acc.accel_max_mps2[2] + 0.01
        jerk = np.abs(np.diff(res.state["acc_accel_request"][:, e])) / dt
        assert jerk.max() <= cfg.acc.jerk_max_mps3 + 1e-3


def test_bad_policy_output_is_refused_and_recorded_not_raised() -> None:
    _, res = _run(lambda ctx: (np.ones((len(ctx["speed"]) + 1, 10)), np.ones(len(ctx["speed"]) + 1)))   # a row too many
    assert (res.reference_status == 3).all()
    assert all("shape" in r for r in res.reference_reasons)
