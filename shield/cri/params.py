"""Parameters of the Context-aware Risk Index (CRI).

Every parameter of the paper lives in one frozen dataclass, :class:`CRIParams`, validated in
``__post_init__``. Values the paper gives (alpha = 0.7, beta = 0.7, eight sectors) are the
defaults; the values it leaves open are documented choices (see each field).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

from shield.cri.checks import finite_number
from shield.cri.enums import StrEnum


class TTCMode(StrEnum):
    """How the TTC factors are computed (:attr:`CRIParams.ttc_mode`; see its description)."""

    PAPER = "paper"
    EXTENT = "extent"
    CONFLICT = "conflict"


#: The values of :class:`TTCMode`, in order.
TTC_MODES = tuple(m.value for m in TTCMode)


def _check_finite(name: str, value: Any) -> float:
    return finite_number(f"CRIParams.{name}", value)


@dataclass(frozen=True)
class CRIParams:
    """All parameters of one CRI assessment.

    Attributes:
        alpha: Weight of the cumulative spatial risk against the peak factor in the
            probabilistic-max fusion, in [0, 1]. Paper: 0.7.
        beta: Weight of the risk-vector magnitude against the peak sector risk in the
            vector-max fusion, in [0, 1]. Paper: 0.7.
        speed_ref: Neutrality point of the speed modulation exp(f_speed - speed_ref) /
            exp(speed_ref) = exp(f_speed - 2 speed_ref) [-], any finite value >= 0. The paper
            calls it "calibrated" but gives no value. Default 0.5: the modulation is then
            exp(f_speed - 1) < 1 (f_speed < 1), so each object's CRI stays in [0, 1]. Below 0.5
            the modulation can exceed 1 and so can one object's CRI, up to
            :attr:`cri_object_bound` = exp(1 - 2 speed_ref) (e = 2.718 at 0); above 0.5 every
            CRI shrinks.
        epsilon: Small constant in TTC = |dp| / (|v| + epsilon) [m/s]. Default 1e-3 m/s.
        t_reaction: RSS reaction time [s]. Default 0.5 s (a common RSS choice; the paper gives
            no value).
        a_max: RSS maximum acceleration during the reaction time [m/s^2]. Default 3.0.
        a_min: RSS minimum braking deceleration [m/s^2], > 0. Default 4.0.
        n_sectors: Number of direction sectors around the ego, >= 1. Paper: 8.
        min_reach: Minimum reach of the safety envelope [m]: at low speed d_rss tends to zero,
            so the envelope never shrinks below this bumper-to-bumper gap. Default 5 m.
        lateral_lanes: Lateral half-width of the envelope in lane widths, measured from the
            ego's centre to the object's centre. It is capped at (lanes - 0.5) lane widths, so a
            one-lane road covers only its own lane and a multi-lane road the own lane and one
            neighbour on each side. Default 1.5.
        crossing_envelope: If True, objects crossing the ego's path (relative heading within
            ``crossing_angle`` of 90 degrees) get a lateral reach of their own RSS stopping
            distance (the crossing object following a stopped point in the ego's path), so
            that crossing traffic at intersections enters the envelope before it reaches the
            ego's lane. If False, only the lane-based reach applies. Default True.
        crossing_angle: Half-width of the heading band around 90 degrees that counts as
            crossing [deg], in [0, 90]. Default 45.
        ttc_mode: How the directional TTC is computed:
            ``"paper"`` (default) exactly as written: TTC_dir = |dp_dir| / (|v_dir| + eps)
            from centre to centre. ``"extent"`` uses the gap between the two bodies along each
            axis (centre distance minus the half-extents); an axis on which the bodies already
            overlap carries no approach risk (the other axis decides contact), and overlap on
            both axes is contact (factor 1). ``"conflict"`` is conflict-aware: the two bodies
            (boxes in the ego frame) are moved at constant relative velocity and the factor is
            exp(-TTC) of their first contact, put on the axis that closes last, or zero when
            they do not touch within ``conflict_horizon``; f_orientation then only counts for
            objects on such a collision course.
        conflict_horizon: Look-ahead of the ``"conflict"`` mode [s], > 0. Default 6 s.
    """

    alpha: float = 0.7
    beta: float = 0.7
    speed_ref: float = 0.5
    epsilon: float = 1e-3
    t_reaction: float = 0.5
    a_max: float = 3.0
    a_min: float = 4.0
    n_sectors: int = 8
    min_reach: float = 5.0
    lateral_lanes: float = 1.5
    crossing_envelope: bool = True
    crossing_angle: float = 45.0
    ttc_mode: str = "paper"
    conflict_horizon: float = 6.0

    def __post_init__(self) -> None:
        for name in ("alpha", "beta"):
            v = _check_finite(name, getattr(self, name))
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"CRIParams.{name} must be in [0, 1], got {v!r}")
        v = _check_finite("speed_ref", self.speed_ref)
        if v < 0.0:
            raise ValueError(f"CRIParams.speed_ref must be >= 0, got {v!r}")
        for name in ("epsilon", "a_min", "conflict_horizon"):
            v = _check_finite(name, getattr(self, name))
            if v <= 0.0:
                raise ValueError(f"CRIParams.{name} must be > 0, got {v!r}")
        for name in ("t_reaction", "a_max", "min_reach", "lateral_lanes"):
            v = _check_finite(name, getattr(self, name))
            if v < 0.0:
                raise ValueError(f"CRIParams.{name} must be >= 0, got {v!r}")
        v = _check_finite("crossing_angle", self.crossing_angle)
        if not 0.0 <= v <= 90.0:
            raise ValueError(f"CRIParams.crossing_angle must be in [0, 90] degrees, got {v!r}")
        if isinstance(self.n_sectors, bool) or not isinstance(self.n_sectors, int):
            raise TypeError(f"CRIParams.n_sectors must be an int, got {self.n_sectors!r}")
        if self.n_sectors < 1:
            raise ValueError(f"CRIParams.n_sectors must be >= 1, got {self.n_sectors!r}")
        if not isinstance(self.crossing_envelope, bool):
            raise TypeError(f"CRIParams.crossing_envelope must be a bool, got {self.crossing_envelope!r}")
        if self.ttc_mode not in TTC_MODES:
            raise ValueError(f"CRIParams.ttc_mode must be one of {TTC_MODES}, got {self.ttc_mode!r}")

    @classmethod
    def from_dict(cls, values: dict[str, Any] | None) -> CRIParams:
        """Build parameters from a mapping of field names; unknown names are an error."""
        values = dict(values or {})
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown CRIParams field(s): {', '.join(unknown)}")
        return cls(**values)

    def replace(self, **changes: Any) -> CRIParams:
        """Return a copy with some fields changed (validated again)."""
        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of all fields."""
        return asdict(self)

    @property
    def sector_centres(self) -> tuple[float, ...]:
        """Central angle theta_d of each sector [rad]: k * 2 pi / n."""
        return tuple(2.0 * math.pi * k / self.n_sectors for k in range(self.n_sectors))

    @property
    def cri_object_bound(self) -> float:
        """Least upper bound of one object's CRI (and so of every sector risk R_d) [-].

        CRI = [alpha f_spatial + (1 - alpha) max_i f_i] exp(f_speed - speed_ref) / exp(speed_ref).
        Every factor f_i is in [0, 1], so f_spatial = 1 - prod(1 - f_i) and the bracket are in
        [0, 1]; the bracket reaches 1 (f_orientation = 1 for a heading difference of 91.125
        degrees). f_speed is a logistic in (0, 1) that tends to 1 as the ego's speed grows.
        Hence CRI < exp(1 - 2 speed_ref), approached but not reached: 1 at the default
        speed_ref = 0.5, exp(0.5) = 1.649 at 0.25, e = 2.718 at 0.
        """
        return math.exp(1.0 - 2.0 * self.speed_ref)

    @property
    def cri_final_bound(self) -> float:
        """Least upper bound of CRI_final.

        R_vector is largest when every sector within 90 degrees of one direction is at its
        largest value B = :attr:`cri_object_bound`, so CRI_final <= B * (beta * sum(max(cos(
        theta_d - phi), 0)) + (1 - beta)), maximised over phi. For eight sectors (four adjacent
        sectors at B) that is B (0.7 * 2 * (cos 22.5 deg + cos 67.5 deg) + 0.3) = 2.129 B: at the
        default B = 1, CRI_final is *not* bounded by 1.
        """
        n = self.n_sectors
        best = 0.0
        # the maximum over phi is reached with phi at a sector centre or half-way between two
        for j in range(2 * n):
            phi = math.pi * j / n
            s = sum(max(math.cos(2.0 * math.pi * k / n - phi), 0.0) for k in range(n))
            best = max(best, s)
        return (self.beta * best + (1.0 - self.beta)) * self.cri_object_bound
