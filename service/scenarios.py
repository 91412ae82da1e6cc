"""User units to a :class:`simcore.Scenario`, once: the CLI, the REST API and dataset specs all build it here.

Users give lengths in mm, angles in degrees, speeds in r/min and torques in N·m; simcore takes SI. Any field
left as None keeps the named preset's value. Physics checks stay simcore's: an impossible parameter raises
:class:`simcore.InvalidParameter` naming it.

The cost of a signal is bounded here too, before it runs: :func:`integration_steps` estimates the RK4 steps
:func:`simcore.simulate` will take, and :func:`build_scenario` refuses (``LimitExceeded``, naming
``GEARCM_MAX_INTEGRATION_STEPS``) a scenario above the limit. The fast integrator's work does not grow with
the record but with the settling time plus one pinion revolution at its step, so it grows as 1/speed.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import simcore
from service.exceptions import InvalidSpec, LimitExceeded
from simcore import IntegrationCost, integration_steps

__all__ = [
    "DEFAULT_CRACK_ANGLE_DEG",
    "DEFAULT_PRESET",
    "IntegrationCost",
    "ScenarioInputs",
    "base_scenario",
    "build_scenario",
    "check_integration_cost",
    "integration_steps",
]

#: The preset used when a request names none: the extended model (trochoid fillet, fillet foundation with the
#: crack in it, profile-gap excitation, wheel wear). ``paper`` is the paper's own simplified model.
DEFAULT_PRESET = "extended"
#: Crack angle to the tooth centre-line (deg) when a request gives none (the paper's 45°).
DEFAULT_CRACK_ANGLE_DEG = 45.0


@dataclass(frozen=True)
class ScenarioInputs:
    """One scenario as a user writes it; None keeps the preset's value.

    Attributes
    ----------
    preset : str
        Named simcore parameter set (``simcore.preset``).
    speed_rpm, torque_nm : float, optional
        Pinion speed (r/min) and torque (N·m).
    crack_length_mm, crack_angle_deg : float
        Root crack on pinion tooth 0 (mm; 0 = none) and its angle to the centre-line (deg).
    wear_cycles : float
        Archard wear cycles (pinion revolutions; 0 = none).
    wear_coefficient_m2_n : float, optional
        Archard wear coefficient k (m²/N); default simcore's.
    fillet_foundation : bool, optional
        Include the fillet-foundation compliance.
    teeth_pinion, teeth_wheel : int, optional
    module_mm, face_width_mm, pressure_angle_deg : float, optional
        Gear-pair geometry in mm and degrees.
    duration_s, sample_rate_hz, seed, integrator : optional
        The sensor: record length (s), rate (Hz), noise seed, and integrator (``fast`` or ``rk4``).
    snr_db : float, optional
        Additive white-noise SNR (dB); None = noiseless (the presets are noiseless too).
    """

    preset: str = DEFAULT_PRESET
    speed_rpm: float | None = None
    torque_nm: float | None = None
    crack_length_mm: float = 0.0
    crack_angle_deg: float = DEFAULT_CRACK_ANGLE_DEG
    wear_cycles: float = 0.0
    wear_coefficient_m2_n: float | None = None
    fillet_foundation: bool | None = None
    teeth_pinion: int | None = None
    teeth_wheel: int | None = None
    module_mm: float | None = None
    face_width_mm: float | None = None
    pressure_angle_deg: float | None = None
    duration_s: float | None = None
    sample_rate_hz: float | None = None
    snr_db: float | None = None
    seed: int | None = None
    integrator: str | None = None


#: The parameter groups of a scenario that an asset or a dataset spec may override field by field (SI names).
_OVERRIDABLE = {"gear": simcore.GearPair, "model": simcore.MeshModel, "supports": simcore.Supports}


def base_scenario(preset: str, **overrides: Mapping[str, Any] | None) -> simcore.Scenario:
    """The preset ``preset`` with some fields of its gear pair, mesh model or supports replaced.

    Parameters
    ----------
    preset : str
        simcore preset name.
    **overrides
        ``gear``, ``model``, ``supports``: mappings of field -> value in simcore's SI names (``module_m``,
        ``teeth_pinion``, ``fillet_foundation``, ``stiffness_n_m``, ...).

    Raises
    ------
    InvalidSpec
        An unknown group or field, or a value simcore refuses; the field is named ``gear.module_m`` etc.
    """
    try:
        sc = simcore.preset(preset)
    except simcore.SimcoreError as exc:
        raise InvalidSpec("preset", str(exc)) from None
    changes = {}
    for group, values in overrides.items():
        if group not in _OVERRIDABLE:
            raise InvalidSpec(group, f"unknown parameter group; the groups are {', '.join(_OVERRIDABLE)}")
        if not values:
            continue
        if not isinstance(values, Mapping):
            raise InvalidSpec(group, f"must be a table of field = value, got {type(values).__name__}")
        known = {f.name: f for f in dataclasses.fields(_OVERRIDABLE[group])}
        for name, value in values.items():
            if name not in known:
                raise InvalidSpec(f"{group}.{name}", f"unknown field; the fields are {', '.join(known)}")
            if isinstance(value, (Mapping, list, tuple)) or value is None:
                raise InvalidSpec(f"{group}.{name}", f"must be a number, a boolean or a string, got {value!r}")
        try:
            changes[group] = dataclasses.replace(getattr(sc, group), **dict(values))
        except simcore.SimcoreError as exc:
            name = getattr(exc, "name", "") or next(iter(values))
            raise InvalidSpec(f"{group}.{name}", str(exc)) from None
        except TypeError as exc:
            raise InvalidSpec(group, str(exc)) from None
    return dataclasses.replace(sc, **changes) if changes else sc


def _given(**values) -> dict:
    return {k: v for k, v in values.items() if v is not None}


def _faults(i: ScenarioInputs) -> simcore.FaultState:
    if i.crack_length_mm < 0:
        raise simcore.InvalidParameter("crack_length_mm", i.crack_length_mm, ">= 0")
    if i.wear_cycles < 0:
        raise simcore.InvalidParameter("wear_cycles", i.wear_cycles, ">= 0")
    cracks = (
        (simcore.Crack(i.crack_length_mm * 1e-3, math.radians(i.crack_angle_deg)),) if i.crack_length_mm else ()
    )
    wear = None
    if i.wear_cycles:
        wear = simcore.Wear(i.wear_cycles, **_given(coefficient_m2_n=i.wear_coefficient_m2_n))
    return simcore.FaultState(cracks=cracks, wear=wear)


def build_scenario(
    inputs: ScenarioInputs,
    base: simcore.Scenario | None = None,
    *,
    check_cost: bool = True,
    max_integration_steps: int | None = None,
) -> simcore.Scenario:
    """The SI scenario of ``inputs``, on ``base`` (default: the preset ``inputs.preset``).

    With ``check_cost`` (the default) a scenario whose :func:`integration_steps` exceed
    ``max_integration_steps`` (default: the ``GEARCM_MAX_INTEGRATION_STEPS`` setting of this process) raises
    LimitExceeded; pass False only for a scenario that is not integrated (``gearcm tvms``).
    """
    sc = _assemble(inputs, base)
    if check_cost:
        check_integration_cost(sc, max_integration_steps)
    return sc


def _assemble(inputs: ScenarioInputs, base: simcore.Scenario | None) -> simcore.Scenario:
    i = inputs
    sc = base if base is not None else simcore.preset(i.preset)
    gear_changes = _given(
        teeth_pinion=i.teeth_pinion,
        teeth_wheel=i.teeth_wheel,
        module_m=None if i.module_mm is None else i.module_mm * 1e-3,
        face_width_m=None if i.face_width_mm is None else i.face_width_mm * 1e-3,
        pressure_angle_rad=None if i.pressure_angle_deg is None else math.radians(i.pressure_angle_deg),
    )
    sensor_changes = _given(
        duration_s=i.duration_s, sample_rate_hz=i.sample_rate_hz, seed=i.seed, integrator=i.integrator
    )
    sensor_changes["snr_db"] = i.snr_db
    return dataclasses.replace(
        sc,
        gear=dataclasses.replace(sc.gear, **gear_changes) if gear_changes else sc.gear,
        operating=dataclasses.replace(sc.operating, **_given(speed_rpm=i.speed_rpm, torque_nm=i.torque_nm)),
        model=dataclasses.replace(sc.model, **_given(fillet_foundation=i.fillet_foundation)),
        sensor=dataclasses.replace(sc.sensor, **sensor_changes),
        faults=_faults(i),
    )


# -- cost of a simulation ------------------------------------------------------------------------------------


def check_integration_cost(sc: simcore.Scenario, max_steps: int | None = None) -> IntegrationCost:
    """LimitExceeded if ``sc`` would cost more than ``max_steps`` integration steps (default: the
    ``GEARCM_MAX_INTEGRATION_STEPS`` setting); the message names the limit, its value, and the lowest speed
    (fast) or longest duration (rk4) that would fit."""
    limit = int(max_steps) if max_steps is not None else max_integration_steps_setting()
    cost = integration_steps(sc)
    if cost.steps <= limit:
        return cost
    speed = sc.operating.speed_rpm
    if cost.integrator == "rk4":
        longest = max(0.0, limit / cost.steps_per_s - cost.settle_s - simcore.ANTIALIAS_PAD_S)
        hint = f"a duration_s of at most {longest:.3g} s, or the fast integrator, would fit"
        what = f"settling {cost.settle_s:g} s plus the {cost.span_s:.4g} s record"
    else:
        revolution_s = limit / cost.steps_per_s - cost.settle_s
        hint = (
            f"speed_rpm of at least {60.0 / revolution_s:.3g} would fit"
            if revolution_s > 0
            else "a shorter settling time would be needed"
        )
        what = f"settling {cost.settle_s:g} s plus one pinion revolution of {cost.span_s:.4g} s at {speed:g} r/min"
    raise LimitExceeded(
        f"this simulation needs about {cost.steps:.4g} integration steps ({what}, at "
        f"{cost.steps_per_s:.4g} steps/s); this service integrates at most {limit} "
        f"(GEARCM_MAX_INTEGRATION_STEPS): {hint}"
    )


def max_integration_steps_setting() -> int:
    """``GEARCM_MAX_INTEGRATION_STEPS`` of this process's environment (the service's default when unset)."""
    return _setting_for(os.environ.get("GEARCM_MAX_INTEGRATION_STEPS"))


@lru_cache(maxsize=8)
def _setting_for(raw: str | None) -> int:  # keyed on the variable: a dataset job builds thousands of scenarios
    from service.settings import load_settings

    return load_settings().max_integration_steps
