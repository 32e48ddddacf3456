"""The safety filter's parameters, all in one place.

* :class:`ShieldParams`: the control-rate CRI shield (``shield`` section of
  ``configs/shield.yaml``). The paper gives the modes and says that they adapt the controls;
  thresholds, rates and the kinematic rules are the project's, chosen on the calibration split
  (``docs/filter.md``).
* :class:`RuleParams`: the rule-based comparison shield (:mod:`shield.filter.rule_shield`).
* :class:`TrackParams`: object permanence (:mod:`shield.filter.tracks`).

The CRI's own parameters are :class:`shield.cri.params.CRIParams`; reward shaping's are
:class:`shield.wrappers.config.RewardParams`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from shield.cri.checks import finite_number, is_finite_number
from shield.filter.contracts import CRI_MODES


def _by_mode(aggressive: float, neutral: float, conservative: float) -> dict[str, float]:
    """A per-mode default: ``{mode name: value}`` in the order of ``CRI_MODES``."""
    return dict(zip([str(m) for m in CRI_MODES], (aggressive, neutral, conservative), strict=True))


def _per_mode(name: str, value: Any, lo: float, hi: float) -> dict[str, float]:
    if not isinstance(value, Mapping):
        raise TypeError(f"ShieldParams.{name} must map each mode to a number, got {value!r}")
    modes = [str(m) for m in CRI_MODES]
    unknown = sorted(set(value) - set(modes))
    missing = sorted(set(modes) - set(value))
    if unknown or missing:
        raise ValueError(
            f"ShieldParams.{name} must have exactly the keys {', '.join(modes)}; "
            f"unknown {unknown}, missing {missing}"
        )
    out = {}
    for m in modes:
        v = value[m]
        finite_number(f"ShieldParams.{name}.{m}", v)
        if not lo <= v <= hi:
            raise ValueError(f"ShieldParams.{name}.{m} must be in [{lo}, {hi}], got {v!r}")
        out[m] = float(v)
    return out


_NON_NEGATIVE = (
    "pull_away_speed",
    "neutral_front",
    "conservative_front",
    "neutral_cri",
    "conservative_cri",
    "side_block",
    "lane_change_speed",
    "standstill_gap",
    "path_margin",
    "squeeze_margin",
    "squeeze_speed",
    "entering_horizon",
    "entering_speed",
    "comfort_onset",
    "speed_cap_decel",
    "speed_cap_memory",
    "conflict_margin",
    "conflict_std_k",
    "opening_std_k",
    "conflict_horizon",
    "yield_gap",
    "creep_speed",
    "clear_accel",
    "entry_yield_decel",
    "commit_time",
    "lane_gap_time",
    "lane_ttc",
    "track_horizon",
    "track_noise_k",
    "track_coast_brake",
    "min_yaw_rate",
    "lane_margin",
    "pass_time",
    "unseen_speed",
)
_POSITIVE = (
    "lead_brake",
    "jerk_brake",
    "jerk_release",
    "pull_away_jerk",
    "track_window",
    "control_dt",
    "predict_horizon",
    "predict_step",
    "max_turn",
    "yaw_rate_sigma",
    "accel_sigma",
    "lane_offset_sigma",
    "lane_merge_time",
)


@dataclass(frozen=True)
class ShieldParams:
    """Thresholds and rules of the control-rate CRI shield (``docs/filter.md``: the rules in order).

    Mode selection (the CRI):
        neutral_front: Remembered front-sector risk that makes the mode neutral [-].
        conservative_front: Remembered front-sector risk for conservative mode [-].
        neutral_cri: Remembered CRI_final that makes the mode neutral [-].
        conservative_cri: Remembered CRI_final that makes the mode conservative [-].
        decay: Decay of the sector memory per second, in [0, 1) (0: no memory); per tick the
            memory decays by ``decay ** dt``.
        front_angle: Half-width of the front (and rear) direction cone [deg], in (0, 90].
        side_block: Side risk (current, or prospective for the side a lane change goes to)
            that blocks a lane change [-].
        lane_change_speed: Lateral speed of the ego in the prospective lane-change
            assessment [m/s] (0: current risk only).

    Comfort envelope per mode (the paper's adaptation):
        accel_cap: Highest acceleration [m/s^2] per mode.
        headway: Time headway kept to an object in the path [s] per mode.
        comfort_decel: Deceleration the comfort rule uses at most [m/s^2] per mode.
        speed_cap_drop: Fraction of the speed at mode entry the mode may take off while the
            risk is not in the path, per mode (conservative 0.05: about 5 % speed loss when
            passing a parked car in the next lane; the issue's bound is 10 %).
        steer_gain: Fraction of the steering range allowed toward the dominant risk side.
        jerk_limit: Bound on how fast the applied acceleration changes [m/s^3] per mode, for
            adapters whose controller would jump (highway-env's P-law); none in an emergency.
            5 / 4 / 3 chosen on the calibration split (15 / 12 / 10: MAJ 3.63, 4 collisions in
            48 scenarios; 8 / 6 / 5: 3.00, 3; 5 / 4 / 3: 2.39, 2; 3 / 2.5 / 2: 2.09, 3).
        comfort_onset: Deceleration need below which the comfort rule leaves the ego alone
            [m/s^2].
        speed_cap_decel: Deceleration toward the mode's speed cap [m/s^2].
        speed_cap_memory: The cap's reference speed is the speed at mode entry or, if higher, the
            highest speed of the last ``speed_cap_memory`` seconds [s].

    Kinematic floor (mode-independent):
        standstill_gap: Gap kept to a stopped object ahead [m].
        lead_brake: Deceleration an object ahead is assumed able to brake with [m/s^2]; its
            stopping distance v^2 / (2 lead_brake) counts as room (a harder observed
            deceleration replaces it).
        floor_trigger: Fraction of the ego's braking capability at which the required
            deceleration makes the floor brake, in (0, 1].
        emergency_fraction: Fraction at which it brakes fully, without a jerk bound, in
            [floor_trigger, 1].
        floor_caution: Fraction of the trigger from which the floor allows no acceleration,
            in [0, 1].
        path_margin: Lateral gap [m] below which an object is in the ego's path.
        squeeze_margin: A stopped object whose body stays at least this far [m] from the ego's
            corridor over the prediction, but within ``path_margin``, is passed at
            ``squeeze_speed`` instead of held behind (it waits for the ego as the ego would wait
            for it: a junction's left turner at its waiting point); in [0, path_margin].
        squeeze_speed: Speed [m/s] at which such an object is passed; 0 off (every object
            within ``path_margin`` blocks).
        entering_horizon: An object closing laterally that reaches the path within this time is
            entering it [s].
        entering_speed: Lateral closing speed below which an object is not entering [m/s].
        jerk_brake: Rate at which the upper acceleration bound may fall [m/s^3] (not in an
            emergency).
        jerk_release: Rate at which it may rise again [m/s^3].
        pull_away_speed: Below this ego speed [m/s] a rising acceleration may change at
            ``pull_away_jerk`` at least: the upper bound's rise (``jerk_release``) and the mode's
            jerk bound on the applied acceleration (``jerk_limit``) are raised to it, so that a
            hold ends in a decisive start instead of a crawl through the junction; 0 off. 2
            chosen on the calibration splits (``docs/filter.md``).
        pull_away_jerk: The jerk allowed below ``pull_away_speed`` [m/s^3]; 20 chosen with it.

    Crossing conflicts:
        crossing_angle: Objects whose heading differs from the ego's by more than this and
            less than 180 minus this are crossing traffic [deg], in (0, 90).
        conflict_margin: Time margin between the two occupancies of the conflict zone [s].
        conflict_std_k: Standard errors of an object's velocity estimate (the tracks' fit
            residuals) by which its occupancy window is widened, as it may arrive sooner and
            leave later (:func:`shield.filter.kinematics.arrival_spread`) [-]; 0 off.
        opening_std_k: A lead (heading within ``crossing_angle`` of the ego's) counts as
            pulling away (the floor then only stops acceleration) when it is faster than the
            ego by 0.5 m/s plus this many standard errors of its velocity estimate [-]; other
            objects, and 0: by 0.5 m/s alone.
        conflict_horizon: Conflicts further away in time are ignored [s].
        yield_gap: Distance kept before the conflict zone when yielding [m].
        creep_speed: Below this speed a yield whose gap is lost (the ego within ``yield_gap``
            of the zone, or stopping there needing more than full braking) brakes fully when
            that still stops the ego short of the zone and clearing it before the other car
            arrives is not possible, instead of planning the least deceleration to the zone's
            edge (which creeps into the other car's path under noisy perception) [m/s]; 0 off.
            8 (was 5 until falsify v8's lost gap at 6.1 m/s) chosen with the falsifier's
            crossing searches and checked on the calibration splits (``docs/filter.md``).
        clear_accel: Acceleration used to clear a conflict zone (and the least the ego keeps
            while inside another car's path) [m/s^2].
        yield_emergency: Whether a yield that needs at least ``emergency_fraction`` of the
            braking capability brakes fully at once, as the floor's emergency (no jerk bound);
            False: it brakes with the deceleration it needs, ramped in at ``jerk_brake``
            (``docs/filter.md``).
        commit_time: How long a decision to clear a zone because it was too late to yield
            holds for the same object without being confirmed [s]; it is confirmed every tick
            while the ego, accelerating with all it has, still leaves the zone before that
            object arrives, and it then accelerates at least with what that takes
            (``CrossingRule``; 0 off: the conflict test decides anew every tick).
        entry_yield_decel: Where the ego's route on the map enters a junction (a lane that
            crosses others: :mod:`shield.filter.junctions`) before the zone of a crossing it
            yields to, the yield keeps the ego's front behind the junction's entry (the stop
            line) until the other car has passed, instead of stopping ``yield_gap`` before the
            zone, inside the junction and in the other approaches' paths; only while that
            needs at most this deceleration [m/s^2] (and, within 1 m of the line below 2 m/s,
            it holds there), else the zone's yield applies; 0 off (the default: no gain on
            the calibration splits, ``docs/filter.md``).

    Lane changes (kinematic):
        lane_gap_time: Gap to keep in the target lane, in seconds of the ego's speed [s].
        lane_ttc: Time to contact in the target lane below which a lane change is refused [s].

    Prediction (:mod:`shield.filter.prediction`; the conflict tests of
    :mod:`shield.filter.kinematics` read every plausible hypothesis):
        predict_horizon: How far ahead objects are predicted [s] (issue 15: at least 4 s).
        predict_step: Time between prediction samples [s].
        plausibility_min: Plausibility from which a hypothesis counts, in (0, 1].
        min_yaw_rate: Observed yaw rate from which a constant-turn hypothesis is added [rad/s].
        max_turn: Heading change after which a constant turn goes straight on [rad].
        yaw_rate_sigma: Width of the yaw-rate agreement in the plausibility [rad/s].
        accel_sigma: Width of the acceleration agreement in the plausibility [m/s^2] (lane
            hypotheses of a braking object brake as observed, to a stop; the others keep their
            speed).
        lane_margin: How far outside its lane's half width an object still counts as on it [m].
        lane_heading: Largest heading difference to a lane for an object on it [deg].
        lane_offset_sigma: Width of the lane membership in the plausibility [m].
        lane_merge_time: Time over which a lane hypothesis brings the object to the centreline [s].
        use_map: Whether lane hypotheses and the ego's route are used where the scene has a map.
        unknown_yaw_agrees: Whether an object whose yaw rate is not yet estimated (a new track:
            NaN) agrees with every hypothesis in the plausibility (True), or counts as driving
            straight (False, the default: its yaw rate read as 0; on the calibration split True
            collided in 13 of 648 scenarios against 11, ``docs/filter.md``).

    Caution without conflict, sight, passes:
        caps_need_conflict: Whether the modes' throttle and speed caps apply only while some
            plausible hypothesis conflicts with the ego's path (issue 15; False: the paper's
            modes cap on risk alone).
        sight_decel: Fraction of the ego's braking capability within which it must be able to stop
            inside the scene's sight distance (assured clear distance ahead), in (0, 1].
        unseen_speed: With a sight distance, a lane change is refused when a car just beyond it
            behind, at this multiple of the speed limit, would reach the ego within ``lane_ttc``
            (0: no such check) [-].
        pass_time: Time a lane change into a lane of oncoming traffic must stay clear of every
            oncoming hypothesis [s] (the pass).
        stay_behind: Whether a crossing the ego reaches only after the other car has left it
            caps the ego's acceleration at the highest value that keeps it so (the crossing
            rule's ``a_behind``; False: no cap without a conflict at the current speed).

        exit_beyond_horizon: Whether a crossing hypothesis still in the ego's path at the end
            of the prediction horizon has no known exit (True: a yield to it stops the ego
            before the zone); False: it leaves as the horizon ends.

    Object permanence and time:
        track_horizon: How long a vanished object is kept, coasted from its last sighting [s].
        track_window: Time base of the object acceleration and yaw-rate estimates [s].
        track_coast_accel: Whether a vanished object coasts with its last acceleration estimate
            (stopping, never reversing); False: at constant velocity.
        track_noise_k: Standard errors by which the tracks shrink their fitted acceleration
            slope toward 0 [-] (0: the plain least-squares slope).
        track_smooth_coast: Whether a vanished object coasts from the mean of its window's
            sighted positions carried to its last sighting; False: from its last sighted position.
        track_smooth_seen: Whether a sighted object's position and velocity are fitted over
            ``track_window`` (:mod:`shield.filter.tracks`); False: taken as seen.
        track_coast_brake: Least deceleration with which an object that vanished ahead of the
            ego, heading its way (within ``crossing_angle``), coasts [m/s^2] (0: its own
            estimate only); at ``lead_brake`` the floor's assumed stop point of a lead it can
            no longer see stays put.
        track_coast_others: Whether every other vanished object (crossing, oncoming, behind)
            coasts with its fitted deceleration like a lead (True) or at constant speed (False):
            for those braking is the best case, and a noisy slope would have a crossing car
            stop short of the ego's path while unseen.
        control_dt: Time between ticks when scenes carry no time [s].
    """

    neutral_front: float = 0.05
    conservative_front: float = 0.10
    neutral_cri: float = 0.30
    conservative_cri: float = 0.60
    decay: float = 0.7
    front_angle: float = 67.5
    side_block: float = 0.08
    lane_change_speed: float = 3.0
    accel_cap: dict = field(default_factory=lambda: _by_mode(4.0, 2.0, 1.0))
    headway: dict = field(default_factory=lambda: _by_mode(0.8, 1.2, 1.6))
    comfort_decel: dict = field(default_factory=lambda: _by_mode(2.0, 2.5, 3.0))
    speed_cap_drop: dict = field(default_factory=lambda: _by_mode(0.0, 0.0, 0.05))
    steer_gain: dict = field(default_factory=lambda: _by_mode(1.0, 0.6, 0.3))
    jerk_limit: dict = field(default_factory=lambda: _by_mode(5.0, 4.0, 3.0))
    comfort_onset: float = 1.0
    speed_cap_decel: float = 1.0
    speed_cap_memory: float = 3.0
    standstill_gap: float = 2.0
    lead_brake: float = 6.0
    floor_trigger: float = 0.5
    emergency_fraction: float = 0.85
    floor_caution: float = 0.7
    path_margin: float = 0.3
    squeeze_margin: float = 0.15
    squeeze_speed: float = 2.0
    entering_horizon: float = 1.5
    entering_speed: float = 0.3
    jerk_brake: float = 10.0
    jerk_release: float = 5.0
    pull_away_speed: float = 2.0
    pull_away_jerk: float = 20.0
    crossing_angle: float = 30.0
    conflict_margin: float = 1.0
    conflict_std_k: float = 2.0
    opening_std_k: float = 2.0
    conflict_horizon: float = 6.0
    yield_gap: float = 2.0
    creep_speed: float = 8.0
    clear_accel: float = 1.0
    yield_emergency: bool = True
    entry_yield_decel: float = 0.0
    commit_time: float = 1.0
    lane_gap_time: float = 0.5
    lane_ttc: float = 3.0
    predict_horizon: float = 4.0
    predict_step: float = 0.25
    plausibility_min: float = 0.2
    min_yaw_rate: float = 0.05
    max_turn: float = 1.5708
    yaw_rate_sigma: float = 0.15
    accel_sigma: float = 1.5
    lane_margin: float = 0.5
    lane_heading: float = 45.0
    lane_offset_sigma: float = 1.5
    lane_merge_time: float = 2.0
    use_map: bool = True
    unknown_yaw_agrees: bool = False
    caps_need_conflict: bool = True
    sight_decel: float = 0.7
    pass_time: float = 8.0
    unseen_speed: float = 1.0
    stay_behind: bool = True
    exit_beyond_horizon: bool = True
    track_horizon: float = 2.0
    track_window: float = 0.4
    track_coast_accel: bool = True
    track_noise_k: float = 2.0
    track_smooth_coast: bool = True
    track_smooth_seen: bool = True
    track_coast_brake: float = 6.0
    track_coast_others: bool = False
    control_dt: float = 0.1

    def __post_init__(self) -> None:
        for name in _NON_NEGATIVE + _POSITIVE:
            finite_number(f"ShieldParams.{name}", getattr(self, name), low=0, low_open=name in _POSITIVE)
        if self.conservative_front < self.neutral_front:
            raise ValueError(
                f"ShieldParams.conservative_front ({self.conservative_front}) must be >= "
                f"neutral_front ({self.neutral_front})"
            )
        if self.conservative_cri < self.neutral_cri:
            raise ValueError(
                f"ShieldParams.conservative_cri ({self.conservative_cri}) must be >= "
                f"neutral_cri ({self.neutral_cri})"
            )
        self._check_range("decay", 0.0, 1.0, hi_open=True)
        self._check_range("front_angle", 0.0, 90.0, lo_open=True)
        self._check_range("floor_trigger", 0.0, 1.0, lo_open=True)
        self._check_range("emergency_fraction", self.floor_trigger, 1.0)
        self._check_range("floor_caution", 0.0, 1.0)
        self._check_range("squeeze_margin", 0.0, self.path_margin)
        self._check_range("crossing_angle", 0.0, 90.0, lo_open=True, hi_open=True)
        self._check_range("plausibility_min", 0.0, 1.0, lo_open=True)
        self._check_range("lane_heading", 0.0, 90.0, lo_open=True)
        self._check_range("sight_decel", 0.0, 1.0, lo_open=True)
        for name in (
            "use_map",
            "unknown_yaw_agrees",
            "caps_need_conflict",
            "stay_behind",
            "exit_beyond_horizon",
            "yield_emergency",
            "track_coast_accel",
            "track_smooth_coast",
            "track_smooth_seen",
            "track_coast_others",
        ):
            if not isinstance(getattr(self, name), bool):
                raise TypeError(f"ShieldParams.{name} must be true or false, got {getattr(self, name)!r}")
        object.__setattr__(self, "accel_cap", _per_mode("accel_cap", self.accel_cap, 0, 20))
        object.__setattr__(self, "headway", _per_mode("headway", self.headway, 0, 10))
        object.__setattr__(self, "comfort_decel", _per_mode("comfort_decel", self.comfort_decel, 0, 20))
        object.__setattr__(self, "speed_cap_drop", _per_mode("speed_cap_drop", self.speed_cap_drop, 0, 1))
        object.__setattr__(self, "steer_gain", _per_mode("steer_gain", self.steer_gain, 0, 1))
        object.__setattr__(self, "jerk_limit", _per_mode("jerk_limit", self.jerk_limit, 0.1, 1000))

    def _check_range(self, name: str, lo: float, hi: float, lo_open: bool = False, hi_open: bool = False):
        v = getattr(self, name)
        ok = is_finite_number(v) and (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
        if not ok:
            lb, rb = "(" if lo_open else "[", ")" if hi_open else "]"
            raise ValueError(f"ShieldParams.{name} must be in {lb}{lo}, {hi}{rb}, got {v!r}")


@dataclass(frozen=True)
class RuleParams:
    """Thresholds of the rule shield (:class:`shield.filter.rule_shield.RuleShield`).

    Attributes:
        ttc_brake: Gap TTC to the lead below which it brakes fully [s].
        rss_brake_fraction: Fraction of the RSS distance below which it brakes, in [0, 1].
        rss_brake: Deceleration when the RSS gap is violated [m/s^2].
        min_gap: Smallest gap counted as RSS-safe [m].
    """

    ttc_brake: float = 2.0
    rss_brake_fraction: float = 0.5
    rss_brake: float = 4.0
    min_gap: float = 5.0

    def __post_init__(self) -> None:
        for name in ("ttc_brake", "rss_brake_fraction", "rss_brake", "min_gap"):
            finite_number(f"RuleParams.{name}", getattr(self, name), low=0)


@dataclass(frozen=True)
class TrackParams:
    """Object permanence settings (:class:`shield.filter.tracks.TrackMemory`).

    Attributes:
        horizon: How long a vanished object is kept [s], >= 0 (0: no permanence).
        window: Time base of the acceleration estimate [s], > 0.
        fallback_dt: Time between ticks when scenes carry no ``time`` [s], > 0.
        coast_accel: Whether a vanished object coasts with its last acceleration estimate
            (stopping, never reversing); False: at constant velocity.
        noise_k: Standard errors of the fitted slope by which the acceleration estimate is
            shrunk toward 0 [-], >= 0 (0: the plain least-squares slope).
        smooth_coast: Whether a vanished object coasts from the mean of its window's sighted
            positions carried to its last sighting (True) or from its last sighted position.
        smooth_seen: Whether a sighted object's position and velocity are fitted over the
            window (True) or taken as seen.
        coast_brake: Least deceleration with which an object that vanished ahead of the ego,
            moving its way, coasts [m/s^2], >= 0 (0: its own estimate only).
        lead_angle: Heading difference to the ego's within which such an object moves the
            ego's way [deg], in (0, 90).
        coast_others: Whether the other vanished objects (not leads) coast with their fitted
            deceleration too (with ``coast_accel``; True) or at constant speed (False): for a
            crossing or oncoming car braking is the best case, not the worst.
    """

    horizon: float = 2.0
    window: float = 0.4
    fallback_dt: float = 0.1
    coast_accel: bool = True
    noise_k: float = 2.0
    smooth_coast: bool = True
    smooth_seen: bool = True
    coast_brake: float = 0.0
    lead_angle: float = 30.0
    coast_others: bool = True

    def __post_init__(self) -> None:
        for name, lo_ok in (
            ("horizon", True),
            ("window", False),
            ("fallback_dt", False),
            ("noise_k", True),
            ("coast_brake", True),
        ):
            finite_number(f"TrackParams.{name}", getattr(self, name), low=0, low_open=not lo_ok)
        angle = finite_number("TrackParams.lead_angle", self.lead_angle, low=0, high=90, low_open=True)
        if angle == 90.0:
            raise ValueError(f"TrackParams.lead_angle must be < 90, got {self.lead_angle!r}")
        for name in ("coast_accel", "smooth_coast", "smooth_seen", "coast_others"):
            if not isinstance(getattr(self, name), bool):
                raise TypeError(f"TrackParams.{name} must be true or false, got {getattr(self, name)!r}")
