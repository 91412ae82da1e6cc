"""A model's operating envelope: the inputs it was trained on, and the reason an input lies outside them.

A model learns features at the speeds, torques and sample rate of its training signals, of one quantity in one
unit. Outside that box its answer is an extrapolation that nothing checked, so the service answers
``state: "unknown"`` with a reason that names the input, its value and the trained range, e.g.
``speed_rpm 1000 outside the trained 350–650 r/min``. The feature-space distance (the model's OOD score) stays
as the second check, for inputs inside the box that still look unlike the training data.

The envelope comes from the model card: ``envelope`` when the card has one (models of an asset's
commissioning, models trained on recordings), else the ranges of the training dataset
(``training_data.dataset.ranges``: the dataset spec's distributions).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

__all__ = ["Envelope", "RELATIVE_TOLERANCE"]

#: Relative slack at the range ends: a speed 0.5 % above the top of the trained range is noise of the speed
#: measurement, not a new operating point (a tachometer or a VFD reading is good to a few tenths of a percent).
RELATIVE_TOLERANCE = 0.01


def _range(raw: Any) -> tuple[float, float] | None:
    """(lo, hi) of a dataset-spec distribution in its JSON form (number, [lo, hi], {min, max}, {values})."""
    if raw is None or isinstance(raw, bool):
        return None
    if isinstance(raw, (int, float)):
        return (float(raw), float(raw)) if math.isfinite(raw) else None
    if isinstance(raw, (list, tuple)) and len(raw) == 2:
        return _range({"min": raw[0], "max": raw[1]})
    if isinstance(raw, Mapping):
        if "min" in raw and "max" in raw:
            try:
                lo, hi = float(raw["min"]), float(raw["max"])
            except (TypeError, ValueError):
                return None
            return (min(lo, hi), max(lo, hi))
        if "values" in raw:
            vals = [float(v) for v in raw["values"] if isinstance(v, (int, float)) and not isinstance(v, bool)]
            return (min(vals), max(vals)) if vals else None
    return None


def _fmt(v: float) -> str:
    return f"{v:.4g}"


@dataclass(frozen=True)
class Envelope:
    """The inputs a model was trained on; None where the card does not say (then that input is not checked).

    Attributes
    ----------
    speed_rpm, torque_nm, sample_rate_hz : (float, float) or None
        Trained ranges: pinion speed (r/min), pinion torque (N·m), sampling rate (Hz).
    quantity, unit : str or None
        Measured quantity and its SI unit.
    """

    speed_rpm: tuple[float, float] | None = None
    torque_nm: tuple[float, float] | None = None
    sample_rate_hz: tuple[float, float] | None = None
    quantity: str | None = None
    unit: str | None = None

    @classmethod
    def from_card(cls, card: Mapping[str, Any]) -> Envelope:
        """The envelope a model card states (``envelope``), or the one its training dataset implies."""
        explicit = card.get("envelope")
        if isinstance(explicit, Mapping):
            src = explicit
        else:
            src = ((card.get("training_data") or {}).get("dataset") or {}).get("ranges") or {}
            src = {**src, "quantity": card.get("quantity"), "unit": card.get("unit")}
        text = {k: src.get(k) if isinstance(src.get(k), str) else None for k in ("quantity", "unit")}
        return cls(
            speed_rpm=_range(src.get("speed_rpm")),
            torque_nm=_range(src.get("torque_nm")),
            sample_rate_hz=_range(src.get("sample_rate_hz")),
            **text,
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON form: ranges as ``[lo, hi]`` lists (the form :meth:`from_card` reads under ``envelope``)."""
        return {
            "speed_rpm": None if self.speed_rpm is None else list(self.speed_rpm),
            "torque_nm": None if self.torque_nm is None else list(self.torque_nm),
            "sample_rate_hz": None if self.sample_rate_hz is None else list(self.sample_rate_hz),
            "quantity": self.quantity,
            "unit": self.unit,
        }

    def reasons(
        self,
        *,
        speed_rpm: float | None = None,
        torque_nm: float | None = None,
        sample_rate_hz: float | None = None,
        quantity: str | None = None,
    ) -> list[str]:
        """Why an input is outside the envelope: one sentence per input outside it (empty: inside).

        An input that is None (not given) or a range the card does not state is not checked.
        """
        out = []
        for name, value, rng, unit in (
            ("speed_rpm", speed_rpm, self.speed_rpm, "r/min"),
            ("torque_nm", torque_nm, self.torque_nm, "N·m"),
            ("sample_rate_hz", sample_rate_hz, self.sample_rate_hz, "Hz"),
        ):
            if value is None or rng is None:
                continue
            lo, hi = rng
            slack = RELATIVE_TOLERANCE * max(abs(lo), abs(hi))
            if not (lo - slack <= value <= hi + slack):
                trained = f"{_fmt(lo)} {unit}" if lo == hi else f"{_fmt(lo)}–{_fmt(hi)} {unit}"
                out.append(f"{name} {_fmt(value)} outside the trained {trained}")
        if quantity is not None and self.quantity is not None and quantity != self.quantity:
            out.append(f"quantity {quantity} is not the trained {self.quantity}")
        return out

    def reason(self, **inputs: float | str | None) -> str | None:
        """:meth:`reasons` joined with ``"; "``, or None when the input is inside the envelope."""
        r = self.reasons(**inputs)
        return "; ".join(r) if r else None
