"""Configuration of the twin's behaviour: the driver, the traffic around the ego, and the road.

Split from :mod:`copacc.data.twin.config` (which re-exports these classes) to keep one concept per
module: here the parameters of *who* drives and *where*; there the vehicle, the ACC, the logger,
the simulation and the protocol. Every parameter carries its unit in its name; the sources of the
default values are in ``docs/twin-realism.md`` and ``TWIN-CALIBRATION.md``.

Examples
--------
>>> from copacc.data.twin.config_behaviour import DriverConfig, TwinConfigError
>>> try:
...     DriverConfig(intent_latent_sd=-0.1).validate("twin.driver")
... except TwinConfigError as err:
...     print(err)
twin.driver.intent_latent_sd = -0.1 is invalid: expected 0 <= value <= 3
"""

from __future__ import annotations

from dataclasses import dataclass, field

from copacc.data.twin._checks import TwinConfigError, check_declared, fail, num, per_intent, probs, ranged

__all__ = ["DriverConfig", "TrafficConfig", "RoadConfig", "TwinConfigError"]


@dataclass
class DriverConfig:
    """The personal driver: desired speed, car following, overtaking decisions, intent, pedals and override.

    The intent of an overtake is chosen at t0 from an urgency score
    ``u = deficit_kmh / intent_deficit_ref_kmh + intent_gap_weight * max(0, 1 - thw / intent_thw_ref_s)
    + eps + latent`` with ``eps ~ N(0, intent_noise)`` and the **latent urgency**
    ``latent ~ N(0, intent_latent_sd)``: a per-event mood that nothing before t0 reveals (it changes no
    behaviour in the context window). ``u < thresholds[0]`` is a flying overtake, ``u >= thresholds[1]``
    an aggressive one, moderate in between. With ``intent_latent_sd = 0`` the intent is the context's,
    up to the small ``intent_noise``, as in earlier versions of the twin.

    The desired acceleration over the passing phase is ``a(t) = A (t / t_p) exp(1 - t / t_p)`` up to
    its peak ``A`` at ``t_p``; after the peak it decays towards the plateau ``profile_sustain * A``
    (``a = A (s + (1 - s) x exp(1 - x))``, ``x = t / t_p``): with ``s = 0`` for every intent the shapes
    differ only in amplitude and peak time (earlier versions); the default gives aggressive overtakes a
    sustained push and flying ones a short burst. ``A`` grows with ``u`` inside the intent, with
    log-normal per-event variability.
    """

    desired_speed_offset_kmh: float = ranged(-5.0, -60, 40, "km/h")   #: desired speed = section speed limit + offset
    follow_time_gap_s: float = ranged(1.4, 0.5, 4, "s")           #: median time gap of manual car following (IIDM)
    follow_time_gap_logsd: float = ranged(0.25, 0, 1)      #: per-encounter log-normal spread of that time gap
    idm_accel_max_mps2: float = ranged(1.0, 0.2, 4, "m/s^2")
    idm_decel_comfort_mps2: float = ranged(2.0, 0.5, 6, "m/s^2")
    idm_standstill_gap_m: float = ranged(2.0, 0, 10, "m")
    idm_range_m: float = ranged(150.0, 20, 500, "m")               #: manual driving follows (IIDM interaction) a lead closer than this
    follow_share: float = ranged(0.5, 0, 1)                #: share of encounters with a long car-following stretch before the pass
    follow_duration_s: list[float] = ranged([20.0, 90.0], 0, 600, "s", kind="pair")  #: its length, uniform
    trigger_time_gap_s: float = ranged(1.8, 0.8, 8, "s")          #: wants to pass when gap < v * this + closing speed * trigger_ttc_s
    trigger_ttc_s: float = ranged(4.0, 0, 30, "s")
    trigger_stuck_deficit_kmh: float = ranged(8.0, 0, 60, "km/h")   #: ...or when stuck behind it (not closing) this much below the desired speed
    trigger_spread: float = ranged(0.15, 0, 1)             #: log-normal spread of the two trigger values per event
    hesitation_prob: float = ranged(0.25, 0, 1)            #: manual: chance of settling behind the lead before deciding to pass
    anticipation_prob: float = ranged(0.75, 0, 1)          #: chance (per encounter) of deciding to pass as soon as the ACC brakes
    check_delay_s: float = ranged(1.0, 0, 5, "s")               #: mean mirror-check time before signalling
    signal_lead_s: float = ranged(1.5, 0.1, 5, "s")               #: median lead of a turn signal switched on before the lateral motion
    signal_lead_logsd: float = ranged(0.5, 0, 1.5)           #: its log-normal spread
    signal_after_prob: float = ranged(0.33, 0, 1)          #: share of lane changes signalled only after the lateral motion starts
    signal_none_prob: float = 0.07           #: share of lane changes not signalled at all
    signal_after_delay_s: list[float] = ranged([0.3, 2.0], 0, 5, "s", kind="pair")  #: signal on this long after t0
    gap_accept_rear_s: float = ranged(4.0, 0, 10, "s")           #: needs a passing-lane vehicle behind to be this many seconds away
    gap_accept_front_m: float = ranged(15.0, 0, 100, "m")
    gap_accept_front_s: float = ranged(1.2, 0, 10, "s")          #: ...and a passing-lane vehicle ahead at least this time gap away
    lane_change_mean_s: float = 6.3          #: log-normal lane-change duration: mean ...
    lane_change_sd_s: float = ranged(2.0, 0, 5, "s")            #: ... and standard deviation (naturalistic, VTTI), clipped to [min, max]
    lane_change_min_s: float = ranged(3.0, 1, 20, "s")
    lane_change_max_s: float = 14.0
    return_margin_m: float = ranged(12.0, 0, 100, "m")            #: ego rear ahead of the lead's front by this much ends the passing phase
    pass_speed_margin_kmh: float = ranged(8.0, 0, 40, "km/h")       #: tolerated speed above the desired speed while passing
    pass_min_rel_speed_kmh: float = ranged(10.0, 0, 40, "km/h")     #: keeps at least this speed advantage over the lead while passing
    intent_deficit_ref_kmh: float = ranged(25.0, 1, 100, "km/h")
    intent_gap_weight: float = ranged(0.4, 0, 5)
    intent_thw_ref_s: float = ranged(2.0, 0.2, 10, "s")
    intent_noise: float = ranged(0.15, 0, 5)
    intent_latent_sd: float = ranged(0.15, 0, 3)           #: latent urgency hidden from the context (0: the context's intent)
    intent_thresholds: list[float] = field(default_factory=lambda: [0.9, 1.2])
    profile_amplitude_mps2: dict[str, float] = field(
        default_factory=lambda: {"flying": 0.15, "moderate": 0.9, "aggressive": 1.6})
    profile_peak_time_s: dict[str, float] = field(
        default_factory=lambda: {"flying": 3.0, "moderate": 3.5, "aggressive": 2.0})
    profile_sustain: dict[str, float] = field(
        default_factory=lambda: {"flying": 0.0, "moderate": 0.25, "aggressive": 0.5})
    amplitude_context_gain: float = ranged(0.5, 0, 3)
    amplitude_noise: float = ranged(0.15, 0, 2)
    peak_time_noise: float = ranged(0.2, 0, 2)
    override_tolerance_mps2: float = ranged(0.3, 0, 3, "m/s^2")     #: presses the throttle when the ACC falls short by more than this ...
    override_reaction_s: float = ranged(0.75, 0.05, 5, "s")        #: ... for a log-normal reaction time of this median
    reaction_logsd: float = ranged(0.4, 0, 1.5)              #: log-normal spread of the press and release reaction times
    override_min_desired_mps2: float = ranged(0.3, 0, 3, "m/s^2")   #: only overrides when they want at least this acceleration
    release_tolerance_mps2: float = ranged(0.05, 0, 3, "m/s^2")     #: releases once wanting less than the ACC's request + this ...
    release_reaction_s: float = ranged(0.75, 0.05, 5, "s")         #: ... for a log-normal reaction time of this median
    pedal_apply_rate_pct_s: float = ranged(40.0, 5, 1000, "%/s")     #: accelerator pedal rate limit, pressing
    pedal_release_rate_pct_s: float = ranged(60.0, 5, 1000, "%/s")   #: ... and releasing
    lane_keep_noise_m: float = ranged(0.06, 0, 0.5, "m")          #: amplitude of lane-keeping wander
    pedal_noise_mps2: float = ranged(0.06, 0, 1, "m/s^2")           #: pedal modulation (manual driving)
    behaviour_spread: float = ranged(0.4, 0, 2)            #: log-normal spread of per-event behavioural style
    behaviour_intent_corr: float = ranged(0.1, -1, 1)       #: weak correlation of style with urgency (paper: negligible)

    def validate(self, p: str) -> None:
        check_declared(self, p)      # the ranges declared with the fields
        num(f"{p}.lane_change_max_s", self.lane_change_max_s, self.lane_change_min_s, 20, "s")   # a bound from another field
        num(f"{p}.signal_none_prob", self.signal_none_prob, 0, 1 - self.signal_after_prob,
            "with signal_after_prob + signal_none_prob <= 1")
        num(f"{p}.lane_change_mean_s", self.lane_change_mean_s, self.lane_change_min_s,
            self.lane_change_max_s, "s")
        th = self.intent_thresholds
        if not isinstance(th, (list, tuple)) or len(th) != 2 or not th[0] < th[1]:
            fail(f"{p}.intent_thresholds", th, "[flying/moderate, moderate/aggressive] with first < second")
        per_intent(f"{p}.profile_amplitude_mps2", self.profile_amplitude_mps2, 0, 4, "m/s^2")
        per_intent(f"{p}.profile_peak_time_s", self.profile_peak_time_s, 0.2, 20, "s")
        per_intent(f"{p}.profile_sustain", self.profile_sustain, 0, 1, "fraction of the peak")


@dataclass
class TrafficConfig:
    """Lead vehicles in the ego lane, traffic in the passing lane, speed limits of the road sections.

    Each encounter happens on a road section whose posted limit is drawn from ``speed_limits_kmh``
    (urban motorway to autoroute); the driver's desired speed and the ACC set speed follow it. Lead
    speeds are truncated below ``desired speed - min_speed_deficit_kmh`` by shrinking their range,
    never by clipping (no point mass). Leads vary their speed in accelerate/brake episodes: Poisson
    arrivals at ``lead_episode_rate_per_min``, each moving the lead towards a new target speed
    (its mean + a uniform draw from ``lead_episode_speed_change_mps``) at a uniform
    ``lead_episode_accel_mps2`` magnitude, jerk limited; an OU fluctuation rides on top. A lead may be
    the last vehicle of a platoon of ``lead_platoon_size`` vehicles at ``lead_platoon_gap_s``, all of
    which the ego passes.
    """

    speed_limits_kmh: list[float] = field(default_factory=lambda: [90.0, 110.0, 130.0])
    speed_limit_probs: list[float] = field(default_factory=lambda: [0.2, 0.3, 0.5])
    lane_width_m: float = ranged(3.5, 2.5, 5, "m")
    truck_fraction: float = ranged(0.35, 0, 1)
    truck_speed_kmh: list[float] = ranged([80.0, 90.0], 40, 160, "km/h", kind="pair")
    car_speed_frac: list[float] = ranged([0.70, 0.89], 0.3, 1.2, "of the speed limit", kind="pair")   #: of the section's limit
    truck_length_m: float = ranged(16.5, 5, 30, "m")
    car_length_m: float = ranged(4.6, 2.5, 8, "m")
    min_speed_deficit_kmh: float = ranged(10.0, 1, 80, "km/h")    #: lead at least this much slower than the driver's desired speed
    lead_speed_noise_mps: float = ranged(0.4, 0, 5, "m/s")      #: standard deviation of the lead's speed fluctuation (OU)
    lead_speed_tau_s: float = ranged(15.0, 0.5, 300, "s")
    lead_episode_rate_per_min: float = ranged(1.5, 0, 20, "1/min")
    lead_episode_speed_change_mps: list[float] = ranged([-6.0, 2.0], -15, 10, "m/s", kind="pair")
    lead_episode_accel_mps2: list[float] = ranged([0.3, 1.5], 0.05, 3, "m/s^2", kind="pair")
    lead_jerk_max_mps3: float = ranged(1.5, 0.1, 10, "m/s^3")
    lead_platoon_prob: float = ranged(0.2, 0, 1)
    lead_platoon_size: list[int] = field(default_factory=lambda: [2, 4])
    lead_platoon_gap_s: float = ranged(1.5, 0.5, 5, "s")
    passing_traffic_prob: float = ranged(0.35, 0, 1)     #: chance a faster vehicle in the passing lane delays the overtake
    passing_traffic_rel_speed_kmh: list[float] = ranged([10.0, 35.0], 1, 80, "km/h", kind="pair")
    passing_traffic_start_m: list[float] = ranged([-150.0, -20.0], -500, 0, "m", kind="pair")
    passing_traffic_platoon_m: list[float] = ranged([0.0, 150.0], 0, 2000, "m", kind="pair")  #: first-to-last extent
    approach_time_s: list[float] = ranged([2.0, 10.0], 0, 120, "s", kind="pair")
    grade_sd_percent: float = ranged(0.5, 0, 8, "%")

    def validate(self, p: str) -> None:
        check_declared(self, p)      # the ranges declared with the fields
        sl = self.speed_limits_kmh
        if not isinstance(sl, (list, tuple)) or not sl:
            fail(f"{p}.speed_limits_kmh", sl, "a non-empty list of speed limits (km/h)")
        for i, v in enumerate(sl):
            num(f"{p}.speed_limits_kmh[{i}]", v, 60, 200, "km/h")
        probs(f"{p}.speed_limit_probs", self.speed_limit_probs, len(sl))
        ps = self.lead_platoon_size
        if not isinstance(ps, (list, tuple)) or len(ps) != 2 or not all(isinstance(k, int) and
                                                                       not isinstance(k, bool) for k in ps) \
                or not 2 <= ps[0] <= ps[1] <= 10:
            fail(f"{p}.lead_platoon_size", ps, "a [low, high] pair of integers, 2 <= low <= high <= 10 (vehicles)")


@dataclass
class RoadConfig:
    """Road geometry and the ordinary (non-overtake) lateral manoeuvres it brings.

    **Curvature** is a function of the distance travelled along a trip: straights of
    ``tangent_length_m`` alternate with curves (left or right) of radius ``curve_radius_m``
    (log-uniform), each a clothoid entry, a circular arc of ``curve_arc_m`` and a clothoid exit of
    length ``clothoid_frac * radius``. It moves the yaw rate, lateral acceleration and steering, not
    the lane channel (the camera measures relative to the lane).

    **Non-overtake manoeuvres**: each cruising stretch between two encounters holds one with
    probability ``manoeuvre_prob``: a *courtesy* lane change (left, held ``courtesy_hold_s``, back;
    for merging traffic or through an interchange), with a vehicle ahead in the right lane that is not
    slower in ``courtesy_target_prob`` of them; or a *drift* (a lateral excursion within the lane,
    ``drift_amplitude_m``, each way ``drift_duration_s``).

    **Map channel**: ``road_curvature`` is logged where a navigation map covers the road:
    ``map_coverage`` of the length, gaps of ``map_gap_m``, with an along-track map error of
    ``map_offset_sd_m`` per trip.
    """

    tangent_length_m: list[float] = ranged([300.0, 3000.0], 0, 50000, "m", kind="pair")
    curve_radius_m: list[float] = ranged([600.0, 5000.0], 100, 1e6, "m", kind="pair")
    curve_arc_m: list[float] = ranged([100.0, 1000.0], 0, 10000, "m", kind="pair")
    clothoid_frac: list[float] = ranged([0.11, 0.4], 0, 2, "of the radius", kind="pair")
    manoeuvre_prob: float = ranged(0.5, 0, 1)
    courtesy_share: float = ranged(0.6, 0, 1)
    courtesy_hold_s: list[float] = ranged([5.0, 40.0], 0, 600, "s", kind="pair")
    courtesy_target_prob: float = ranged(0.5, 0, 1)
    courtesy_target_gap_m: list[float] = ranged([80.0, 150.0], 20, 250, "m", kind="pair")
    drift_amplitude_m: list[float] = ranged([0.3, 1.2], 0, 2, "m", kind="pair")
    drift_duration_s: list[float] = ranged([3.0, 8.0], 0.5, 30, "s", kind="pair")
    map_coverage: float = ranged(0.8, 0, 1)
    map_gap_m: list[float] = ranged([500.0, 3000.0], 1, 1e5, "m", kind="pair")
    map_offset_sd_m: float = ranged(10.0, 0, 500, "m")

    def validate(self, p: str) -> None:
        check_declared(self, p)      # the ranges declared with the fields


