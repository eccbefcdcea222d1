"""The parameters of the dose model: :class:`UVConfig` (the UV-C point lamp: power, target
dose, distance floor, range cut-off and the dose error bound of that cut-off) and
:class:`SprayConfig` (the optional disinfectant spray nozzle). Both are frozen dataclasses,
validated on construction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from disinfect_env.checks import check_bool, check_positive


@dataclass(frozen=True)
class UVConfig:
    """UV-C point lamp carried at the robot's position.

    Attributes:
        enabled: lamp on; when False no UV dose accumulates (coverage stays 0).
        power_w: UV-C radiant power of the lamp P, W (> 0).
        target_dose: dose H a target needs to count as disinfected, J/m^2 (> 0).
            100 J/m^2 = 10 mJ/cm^2, above the ~3.7 mJ/cm^2 that Biasin et al. (2021) report
            for about 3-log SARS-CoV-2 inactivation at 254 nm (in liquid).
        min_distance_m: floor of the lamp-target distance in E = P cos / (4 pi d^2), m (> 0),
            which removes the singularity at d = 0.
        range_m: the lamp's useful range, m (> 0; default inf = no cut-off): targets farther
            than this from the lamp get no dose from it. The dose lost is at most
            P / (4 pi range_m^2) J/m^2 per second of exposure per target (the irradiance
            bound at that distance, cos <= 1), so after t seconds every target's dose is
            within P t / (4 pi range_m^2) of the uncut model's (and never above it). A
            finite range lets the model consider only the targets near the lamp, which is
            what makes large maps fast.
    """

    enabled: bool = True
    power_w: float = 150.0
    target_dose: float = 100.0
    min_distance_m: float = 0.05
    range_m: float = math.inf

    def __post_init__(self) -> None:
        check_bool("UVConfig.enabled", self.enabled)
        check_positive("UVConfig.power_w", self.power_w)
        check_positive("UVConfig.target_dose", self.target_dose)
        check_positive("UVConfig.min_distance_m", self.min_distance_m)
        check_positive("UVConfig.range_m", self.range_m, allow_inf=True)

    def dose_error_bound(self, seconds: float) -> float:
        """Largest dose (J/m^2) the cut-off can remove from a target in ``seconds``."""
        return float(self.power_w) * seconds / (4.0 * math.pi * float(self.range_m) ** 2)


@dataclass(frozen=True)
class SprayConfig:
    """Disinfectant spray nozzle carried at the robot's position (off by default).

    Attributes:
        enabled: spray on; when False the deposit stays 0.
        radius_m: nozzle reach, m (> 0): targets within this distance receive spray.
        rate: deposit per second on a target within reach (deposit units/s, > 0).
        target_deposit: deposit a target needs to count as sprayed (> 0), same units x s.
        line_of_sight: if True a target must also be visible (in front of its face and not
            occluded, as for UV); if False the mist reaches every target within the radius.
    """

    enabled: bool = False
    radius_m: float = 1.0
    rate: float = 1.0
    target_deposit: float = 2.0
    line_of_sight: bool = True

    def __post_init__(self) -> None:
        check_bool("SprayConfig.enabled", self.enabled)
        check_positive("SprayConfig.radius_m", self.radius_m)
        check_positive("SprayConfig.rate", self.rate)
        check_positive("SprayConfig.target_deposit", self.target_deposit)
        check_bool("SprayConfig.line_of_sight", self.line_of_sight)
