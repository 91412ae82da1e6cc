"""Dataset-job specs: what to generate, validated up front, and the parameters of every signal.

A spec is a frozen dataclass read from TOML or JSON (:func:`load_spec`). Its fields are in the units their
names say (mm, deg, r/min, N·m, dB); they are converted to SI only where the simcore scenario is built.

Reproducibility: signal ``i`` of a job depends on ``(spec, i)`` only. Its state comes from a fixed table of
exact per-state counts, shuffled with a generator seeded by ``(seed, n_signals)``; its other parameters are
drawn from ``numpy.random.default_rng([seed, i])`` in a fixed order (one uniform number per parameter,
whether or not the state uses it), so a signal is the same whether it is generated alone, in a shard, or on
another worker.

Parameter fields accept, in TOML or JSON:

- a number: a fixed value, ``speed_rpm = 500``;
- a two-element list ``[min, max]``: uniform over the range (log-uniform for ``wear_cycles``);
- a table ``{min = .., max = .., scale = "linear" | "log"}``: a range with an explicit scale;
- a table ``{values = [..]}``: each value equally likely.

``snr_db`` is a list of equally likely values; ``"none"`` (TOML) or ``null`` (JSON) is a noiseless signal.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import orjson

import classifier
import simcore
from service.exceptions import InvalidSpec, LimitExceeded
from service.scenarios import (
    DEFAULT_CRACK_ANGLE_DEG,
    DEFAULT_PRESET,
    ScenarioInputs,
    base_scenario,
    build_scenario,
)
from service.storage import read_spec_file

__all__ = [
    "STATES",
    "QUANTITY_CHANNELS",
    "Distribution",
    "DatasetSpec",
    "SignalParameters",
    "load_spec",
    "check_limits",
    "state_counts",
    "signal_parameters",
    "scenario",
]

#: The four gear states, in the order used for counts and tables (the classifier's one list).
STATES: tuple[str, ...] = classifier.STATES
#: Feature quantity -> the simulated channel it is computed on.
QUANTITY_CHANNELS: dict[str, str] = {"displacement": "displacement_y", "acceleration": "acceleration_y"}
_SAMPLE_FORMATS = ("float32", "float64")
_MAX_SIGNALS = 10_000_000
# Size estimate of the stored files beyond the samples (bytes), upper bounds fitted to measured shards
# (docs/service.md, "Hardening: jobs and stored files", gives the ratio real / estimated):
#: per shard: MCAP header, software and dataset metadata, summary and footer; the features part's footer
_SHARD_OVERHEAD_BYTES = 32 * 1024
#: per signal: its ``gearcm.signal.<i>`` metadata (the full scenario) and its /features message
_SIGNAL_OVERHEAD_BYTES = 3 * 1024
#: per 0.1 s block: the record and protobuf header of one channel's vibration block ...
_BLOCK_OVERHEAD_BYTES = 64
#: ... and the /operating_state message
_STATE_OVERHEAD_BYTES = 96
#: per signal: its row in a features part (and again in features.parquet)
_FEATURE_ROW_BYTES = 512
#: per job: spec.json, manifest.json, timing.json and the footer of features.parquet
_JOB_OVERHEAD_BYTES = 64 * 1024


@dataclass(frozen=True)
class Distribution:
    """How one scalar parameter is drawn.

    Attributes
    ----------
    kind : {"fixed", "uniform", "log_uniform", "choice"}
    values : tuple of float
        ``(value,)`` for fixed, ``(min, max)`` for the ranges, the candidates for choice.
    """

    kind: str
    values: tuple[float, ...]

    def sample(self, u: float) -> float:
        """The parameter for a uniform number ``u`` in [0, 1)."""
        if self.kind == "fixed":
            return self.values[0]
        if self.kind == "uniform":
            lo, hi = self.values
            return lo + u * (hi - lo)
        if self.kind == "log_uniform":
            lo, hi = (math.log10(v) for v in self.values)
            return 10.0 ** (lo + u * (hi - lo))
        return self.values[min(int(u * len(self.values)), len(self.values) - 1)]

    @property
    def extremes(self) -> tuple[float, ...]:
        """The values to validate: the range ends, or every candidate."""
        return (min(self.values), max(self.values)) if self.kind in ("uniform", "log_uniform") else self.values

    def to_json(self) -> Any:
        """Canonical JSON form (what :meth:`parse` reads back)."""
        if self.kind == "fixed":
            return self.values[0]
        if self.kind == "choice":
            return {"values": list(self.values)}
        scale = "log" if self.kind == "log_uniform" else "linear"
        return {"min": self.values[0], "max": self.values[1], "scale": scale}

    @classmethod
    def parse(cls, name: str, raw: Any, *, log: bool = False, positive: bool = False) -> Distribution:
        """Read a parameter field (see the module docstring); errors name the field."""

        def number(x: Any, what: str) -> float:
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                raise InvalidSpec(name, f"{what} must be a number, got {x!r}")
            v = float(x)
            if not math.isfinite(v):
                raise InvalidSpec(name, f"{what} must be finite, got {x!r}")
            if positive and v <= 0:
                raise InvalidSpec(name, f"{what} must be > 0, got {x!r}")
            return v

        if isinstance(raw, Distribution):
            return raw
        if isinstance(raw, (list, tuple)):
            if len(raw) != 2:
                raise InvalidSpec(
                    name,
                    f"a list is a range [min, max]; got {len(raw)} items (use {{values = [..]}} for a list of values)",
                )
            raw = {"min": raw[0], "max": raw[1]}
        if isinstance(raw, Mapping):
            keys = set(raw)
            if keys == {"values"}:
                values = raw["values"]
                if not isinstance(values, (list, tuple)) or not values:
                    raise InvalidSpec(name, "values must be a non-empty list of numbers")
                return cls("choice", tuple(number(v, "every value") for v in values))
            if keys in ({"min", "max"}, {"min", "max", "scale"}):
                lo, hi = number(raw["min"], "min"), number(raw["max"], "max")
                if lo > hi:
                    raise InvalidSpec(name, f"min ({lo:g}) is greater than max ({hi:g})")
                scale = raw.get("scale", "log" if log else "linear")
                if scale not in ("linear", "log"):
                    raise InvalidSpec(name, f"scale must be 'linear' or 'log', got {scale!r}")
                if scale == "log" and lo <= 0:
                    raise InvalidSpec(name, f"a log scale needs min > 0, got {lo:g}")
                if lo == hi:
                    return cls("fixed", (lo,))
                return cls("log_uniform" if scale == "log" else "uniform", (lo, hi))
            raise InvalidSpec(
                name,
                f"a table must have min and max (and optionally scale), or values; got keys {sorted(keys)}",
            )
        return cls("fixed", (number(raw, "the value"),))


def _snr_choices(raw: Any) -> tuple[float | None, ...]:
    if raw is None or isinstance(raw, str):
        raw = [raw]
    if isinstance(raw, Mapping) and set(raw) == {"values"}:
        raw = raw["values"]
    if isinstance(raw, (int, float)) and not isinstance(raw, bool):
        raw = [raw]
    if not isinstance(raw, (list, tuple)) or not raw:
        raise InvalidSpec("snr_db", f'must be a non-empty list of SNRs in dB ("none" = noiseless), got {raw!r}')
    out: list[float | None] = []
    for v in raw:
        if v is None or (isinstance(v, str) and v.lower() in ("none", "noiseless", "null")):
            out.append(None)
        elif isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InvalidSpec("snr_db", f'every value must be a number in dB or "none", got {v!r}')
        else:
            out.append(float(v))
    return tuple(out)


def _states(raw: Any) -> tuple[tuple[str, float], ...]:
    if isinstance(raw, (list, tuple)):
        raw = {s: 1.0 for s in raw}
    if not isinstance(raw, Mapping) or not raw:
        raise InvalidSpec("states", f"must be a table of state = proportion (states: {', '.join(STATES)})")
    unknown = [k for k in raw if k not in STATES]
    if unknown:
        raise InvalidSpec("states", f"unknown state {unknown[0]!r}; states are {', '.join(STATES)}")
    props = {}
    for k, v in raw.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise InvalidSpec(f"states.{k}", f"proportion must be a number >= 0, got {v!r}")
        props[k] = float(v)
    total = sum(props.values())
    if total <= 0:
        raise InvalidSpec("states", "the proportions sum to 0")
    return tuple((s, props.get(s, 0.0) / total) for s in STATES)


def _integer(name: str, v: Any, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise InvalidSpec(name, f"must be an integer in [{lo}, {hi}], got {v!r}")
    return v


def _real(name: str, v: Any, lo: float, hi: float) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not lo <= v <= hi:
        raise InvalidSpec(name, f"must be a number in [{lo:g}, {hi:g}], got {v!r}")
    return float(v)


@dataclass(frozen=True)
class DatasetSpec:
    """A dataset-generation job.

    Attributes
    ----------
    name : str
        Dataset name (letters, digits, ``_ - .``).
    n_signals : int
        Number of signals.
    states : tuple of (str, float)
        Proportion of every state in :data:`STATES` order, summing to 1. Counts are exact (largest remainder).
    crack_length_mm, crack_angle_deg : Distribution
        Root crack on pinion tooth 0 (cracked and compound signals): length (mm), angle to the centre-line
        (deg).
    wear_cycles : Distribution
        Archard wear cycles (pinion revolutions) of all pinion teeth (worn and compound); ranges are
        log-uniform by default.
    speed_rpm, torque_nm : Distribution
        Pinion speed (r/min) and torque (N·m); the default torque is the preset's ± 20 % (587 N·m for
        ``paper``: 546–820 N·m).
    snr_db : tuple of float or None
        Equally likely signal-to-noise ratios (dB); None is noiseless.
    duration_s, sample_rate_hz : float
        Length (s) and sampling rate (Hz) of every signal.
    seed : int
        Seed of the job; signal ``i`` is drawn from ``default_rng([seed, i])``.
    shard_size : int
        Signals per MCAP shard.
    channels : tuple of str
        Channels recorded in the shards (default all four simulated channels).
    quantity : {"displacement", "acceleration"}
        The channel the feature table is computed on (``displacement_y`` or ``acceleration_y``).
    preset : str
        simcore parameter set of the gear pair (``paper``).
    sample_format : {"float32", "float64"}
        Precision of the samples stored in the shards. float32 (default) halves the shard size and the
        compression time; the features are computed on the stored (rounded) samples, so the feature table can
        be recomputed exactly from the shards.
    gear, model : tuple of (str, value)
        Overrides of fields of the preset's ``simcore.GearPair`` and ``simcore.MeshModel``, in simcore's SI
        names (``teeth_pinion``, ``module_m``, ``fillet_foundation``, ...): how a monitored asset's own gear pair
        is simulated (:mod:`service.assets`). Empty (the default) keeps the preset's; an empty group is left out
        of :meth:`to_dict`, so the hash of a spec without overrides is what it was before they existed.
    """

    name: str
    n_signals: int
    states: tuple[tuple[str, float], ...] = tuple((s, 0.25) for s in STATES)
    crack_length_mm: Distribution = Distribution("uniform", (0.5, 3.0))
    crack_angle_deg: Distribution = Distribution("uniform", (30.0, 60.0))
    wear_cycles: Distribution = Distribution("log_uniform", (1e6, 1e8))
    speed_rpm: Distribution = Distribution("uniform", (400.0, 600.0))
    torque_nm: Distribution | None = None
    snr_db: tuple[float | None, ...] = (None,)
    duration_s: float = 1.0
    sample_rate_hz: float = 20000.0
    seed: int = 0
    shard_size: int = 100
    channels: tuple[str, ...] = tuple(simcore.CHANNEL_UNITS)
    quantity: str = "displacement"
    preset: str = DEFAULT_PRESET
    sample_format: str = "float32"
    gear: tuple[tuple[str, Any], ...] = ()
    model: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name or not all(c.isalnum() or c in "_-." for c in self.name):
            raise InvalidSpec("name", f"must be a non-empty name of letters, digits, _ - . ; got {self.name!r}")
        _integer("n_signals", self.n_signals, 1, _MAX_SIGNALS)
        _integer("shard_size", self.shard_size, 1, 100_000)
        _integer("seed", self.seed, 0, 2**63 - 1)
        _real("duration_s", self.duration_s, 1e-3, 600.0)
        _real("sample_rate_hz", self.sample_rate_hz, 100.0, 1e6)
        if self.preset not in simcore.PRESETS:
            raise InvalidSpec("preset", f"must be one of {', '.join(sorted(simcore.PRESETS))}, got {self.preset!r}")
        if self.quantity not in QUANTITY_CHANNELS:
            raise InvalidSpec("quantity", f"must be one of {', '.join(QUANTITY_CHANNELS)}, got {self.quantity!r}")
        if self.sample_format not in _SAMPLE_FORMATS:
            raise InvalidSpec(
                "sample_format", f"must be one of {', '.join(_SAMPLE_FORMATS)}, got {self.sample_format!r}"
            )
        if not self.channels or len(set(self.channels)) != len(self.channels):
            raise InvalidSpec("channels", f"must be a non-empty list of distinct channels, got {list(self.channels)}")
        for c in self.channels:
            if c not in simcore.CHANNEL_UNITS:
                raise InvalidSpec("channels", f"unknown channel {c!r}; channels are {', '.join(simcore.CHANNEL_UNITS)}")
        if QUANTITY_CHANNELS[self.quantity] not in self.channels:
            raise InvalidSpec(
                "channels",
                f"must include {QUANTITY_CHANNELS[self.quantity]!r}, the channel of "
                f"quantity {self.quantity!r} the features are computed on",
            )
        for group in ("gear", "model"):
            items = getattr(self, group)
            if isinstance(items, Mapping):
                items = tuple(sorted(items.items()))
            object.__setattr__(self, group, tuple(items))
        base_scenario(self.preset, gear=dict(self.gear), model=dict(self.model))  # InvalidSpec("gear.x", ...)
        if self.torque_nm is None:  # the preset's torque ± 20 %
            t0 = simcore.preset(self.preset).operating.torque_nm
            object.__setattr__(self, "torque_nm", Distribution("uniform", (0.8 * t0, 1.2 * t0)))
        for name in ("crack_length_mm", "crack_angle_deg", "wear_cycles", "speed_rpm", "torque_nm"):
            if not isinstance(getattr(self, name), Distribution):
                raise InvalidSpec(name, "must be a Distribution (use DatasetSpec.from_dict for plain values)")
        for v in self.snr_db:
            if v is not None:
                _real("snr_db", v, -20.0, 200.0)
        if self.wear_cycles.kind != "fixed" and min(self.wear_cycles.values) < 0:
            raise InvalidSpec("wear_cycles", "must be >= 0")

    # -- reading and writing ---------------------------------------------------------------------------------

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> DatasetSpec:
        """Build a spec from plain values (a parsed TOML or JSON document); unknown fields are errors."""
        if not isinstance(data, Mapping):
            raise InvalidSpec("(top level)", f"must be a table of fields, got {type(data).__name__}")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise InvalidSpec(unknown[0], f"unknown field; the fields are {', '.join(sorted(known))}")
        for required in ("name", "n_signals"):
            if required not in data:
                raise InvalidSpec(required, "is required")
        kw: dict[str, Any] = {
            k: v
            for k, v in data.items()
            if k
            in (
                "name",
                "n_signals",
                "duration_s",
                "seed",
                "sample_rate_hz",
                "shard_size",
                "quantity",
                "preset",
                "sample_format",
            )
        }
        if "states" in data:
            kw["states"] = _states(data["states"])
        for name, log, positive in (
            ("crack_length_mm", False, True),
            ("crack_angle_deg", False, True),
            ("wear_cycles", True, True),
            ("speed_rpm", False, True),
            ("torque_nm", False, True),
        ):
            if name in data:
                kw[name] = Distribution.parse(name, data[name], log=log, positive=positive)
        if "snr_db" in data:
            kw["snr_db"] = _snr_choices(data["snr_db"])
        for group in ("gear", "model"):
            if group in data:
                if not isinstance(data[group], Mapping):
                    raise InvalidSpec(group, f"must be a table of field = value, got {data[group]!r}")
                kw[group] = tuple(sorted(data[group].items()))
        if "channels" in data:
            ch = data["channels"]
            if isinstance(ch, str):
                ch = [ch]
            if not isinstance(ch, (list, tuple)) or not all(isinstance(c, str) for c in ch):
                raise InvalidSpec("channels", f"must be a list of channel names, got {ch!r}")
            kw["channels"] = tuple(ch)
        return cls(**kw)

    def to_dict(self) -> dict[str, Any]:
        """Canonical plain form: every field, ranges as tables; :meth:`from_dict` reads it back."""
        return {
            "name": self.name,
            "n_signals": self.n_signals,
            "states": dict(self.states),
            "crack_length_mm": self.crack_length_mm.to_json(),
            "crack_angle_deg": self.crack_angle_deg.to_json(),
            "wear_cycles": self.wear_cycles.to_json(),
            "speed_rpm": self.speed_rpm.to_json(),
            "torque_nm": self.torque_nm.to_json(),
            "snr_db": list(self.snr_db),
            "duration_s": self.duration_s,
            "sample_rate_hz": self.sample_rate_hz,
            "seed": self.seed,
            "shard_size": self.shard_size,
            "channels": list(self.channels),
            "quantity": self.quantity,
            "preset": self.preset,
            "sample_format": self.sample_format,
            **{group: dict(getattr(self, group)) for group in ("gear", "model") if getattr(self, group)},
        }

    def base_scenario(self) -> simcore.Scenario:
        """The preset with this spec's gear and model overrides: the scenario every signal starts from."""
        return _base(self.preset, self.gear, self.model)

    def canonical_json(self) -> bytes:
        """UTF-8 JSON of :meth:`to_dict`, sorted keys, no whitespace: the bytes :attr:`sha256` hashes."""
        return orjson.dumps(self.to_dict(), option=orjson.OPT_SORT_KEYS)

    @property
    def sha256(self) -> str:
        """Hex SHA-256 of :meth:`canonical_json`; identifies the job (same spec, same dataset)."""
        return hashlib.sha256(self.canonical_json()).hexdigest()

    def replace(self, **changes: Any) -> DatasetSpec:
        """A copy with some fields changed; plain values are parsed as in :meth:`from_dict`."""
        data = self.to_dict()
        data.update(changes)
        return DatasetSpec.from_dict(data)

    # -- derived ---------------------------------------------------------------------------------------------

    @property
    def n_shards(self) -> int:
        return -(-self.n_signals // self.shard_size)

    def shard_range(self, shard: int) -> range:
        """Signal indices of shard ``shard``."""
        if not 0 <= shard < self.n_shards:
            raise IndexError(f"shard {shard} out of range [0, {self.n_shards})")
        return range(shard * self.shard_size, min((shard + 1) * self.shard_size, self.n_signals))

    @property
    def feature_channel(self) -> str:
        return QUANTITY_CHANNELS[self.quantity]

    @property
    def samples_per_signal(self) -> int:
        """Samples of every channel of one signal (what simcore produces: ``round(duration × rate)``)."""
        return int(round(self.duration_s * self.sample_rate_hz))

    def estimated_shard_bytes(self, n_signals: int | None = None) -> int:
        """Estimated bytes of one shard of ``n_signals`` (default ``shard_size``): its MCAP file and features
        part. Samples × channels × bytes per sample, plus the records around them; see :func:`estimate`."""
        n = self.shard_size if n_signals is None else int(n_signals)
        sample_bytes = 4 if self.sample_format == "float32" else 8
        steps = math.ceil(self.samples_per_signal / max(1, round(0.1 * self.sample_rate_hz)))
        samples = self.samples_per_signal * len(self.channels) * sample_bytes
        per_signal = (
            samples
            + samples // 100  # lz4 may grow incompressible (noisy float64) blocks a little
            + _SIGNAL_OVERHEAD_BYTES
            + steps * (len(self.channels) * _BLOCK_OVERHEAD_BYTES + _STATE_OVERHEAD_BYTES)
            + _FEATURE_ROW_BYTES
        )
        return _SHARD_OVERHEAD_BYTES + n * per_signal

    def estimated_bytes(self) -> dict[str, int]:
        """Estimated sizes (bytes): ``shard`` (the largest shard), ``job`` (every file of the job folder)."""
        full, last = divmod(self.n_signals, self.shard_size)
        shards = full * self.estimated_shard_bytes() + (self.estimated_shard_bytes(last) if last else 0)
        tables = _JOB_OVERHEAD_BYTES + self.n_signals * _FEATURE_ROW_BYTES + self.n_shards * 512
        return {
            "shard": self.estimated_shard_bytes(min(self.shard_size, self.n_signals)),
            "job": shards + tables,
        }

    def validate_physics(self) -> None:
        """Build the simcore scenario at every range end of every state in the spec.

        Raises InvalidSpec naming the spec field of the first invalid parameter (e.g. a crack through the
        tooth root, a sample rate below twice the third mesh harmonic, a signal shorter than two revolutions).
        """
        base = self.base_scenario()
        min_rev = min(self.speed_rpm.extremes) / 60.0 * self.duration_s
        if min_rev < 2.0:
            raise InvalidSpec(
                "duration_s",
                f"{self.duration_s:g} s is {min_rev:.2f} pinion revolutions at "
                f"{min(self.speed_rpm.extremes):g} r/min; the features need at least 2",
            )
        used = {s for s, p in self.states if p > 0}
        probes: list[tuple[str, dict[str, float]]] = []
        for speed in self.speed_rpm.extremes:
            for torque in self.torque_nm.extremes:
                probes.append(("normal", {"speed_rpm": speed, "torque_nm": torque}))
        op = {"speed_rpm": max(self.speed_rpm.extremes), "torque_nm": max(self.torque_nm.extremes)}
        cracks = [
            {"crack_length_mm": q, "crack_angle_deg": b}
            for q in self.crack_length_mm.extremes
            for b in self.crack_angle_deg.extremes
        ]
        wears = [{"wear_cycles": n} for n in self.wear_cycles.extremes]
        if used & {"cracked", "compound"}:
            probes += [("cracked", {**op, **c}) for c in cracks]
        if used & {"worn", "compound"}:
            probes += [("worn", {**op, **w}) for w in wears]
        if "compound" in used:
            probes += [("compound", {**op, **cracks[-1], **w}) for w in wears]
        for state, values in probes:
            p = SignalParameters(
                index=-1,
                state=state,
                crack_length_mm=values.get("crack_length_mm", 0.0),
                crack_angle_deg=values.get("crack_angle_deg", DEFAULT_CRACK_ANGLE_DEG),
                wear_cycles=values.get("wear_cycles", 0.0),
                speed_rpm=values["speed_rpm"],
                torque_nm=values["torque_nm"],
                snr_db=None,
                noise_seed=0,
            )
            try:
                sc = _build(base, self, p)
                simcore.mesh_stiffness(sc.gear, sc.model, sc.faults, sc.operating)
            except simcore.SimcoreError as exc:
                field_name = _SIMCORE_FIELDS.get(getattr(exc, "name", ""), None)
                if field_name is None:  # BrokenTooth and friends: blame the fault being probed
                    field_name = "crack_length_mm" if state in ("cracked", "compound") else "wear_cycles"
                at = ", ".join(f"{k}={v:g}" for k, v in values.items())
                raise InvalidSpec(field_name, f"invalid for a {state} gear at {at}: {exc}") from None


_SIMCORE_FIELDS = {
    "crack.length_m": "crack_length_mm",
    "crack.angle_rad": "crack_angle_deg",
    "wear.cycles": "wear_cycles",
    "speed_rpm": "speed_rpm",
    "torque_nm": "torque_nm",
    "sample_rate_hz": "sample_rate_hz",
    "duration_s": "duration_s",
    "snr_db": "snr_db",
    "preset": "preset",
}


def load_spec(path: str | os.PathLike) -> DatasetSpec:
    """Read a spec from a ``.toml`` or ``.json`` file; errors name the file and the field."""
    return DatasetSpec.from_dict(read_spec_file(path))


def _size(n: float) -> str:
    for unit, scale in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{int(n)} bytes"


def check_limits(spec: DatasetSpec, limits: Any) -> dict[str, int]:
    """Refuse a spec above the size limits of ``limits`` (a :class:`~service.settings.Settings`, or any object
    with some of ``max_shard_bytes``, ``max_job_bytes``, ``max_job_signals``, ``max_signal_samples``; a missing
    or None one is not checked). Returns :meth:`DatasetSpec.estimated_bytes`.

    Raises LimitExceeded naming the limit's variable (``GEARCM_MAX_SHARD_BYTES``, ...) and its value.
    """
    max_signals = getattr(limits, "max_job_signals", None)
    if max_signals is not None and spec.n_signals > max_signals:
        raise LimitExceeded(
            f"n_signals={spec.n_signals}; a job may generate at most {max_signals} signals (GEARCM_MAX_JOB_SIGNALS)"
        )
    max_samples = getattr(limits, "max_signal_samples", None)
    per_signal = spec.duration_s * spec.sample_rate_hz
    if max_samples is not None and per_signal > max_samples:
        raise LimitExceeded(
            f"duration_s × sample_rate_hz = {per_signal:.6g} samples per signal; at most "
            f"{max_samples} (GEARCM_MAX_SIGNAL_SAMPLES)"
        )
    est = spec.estimated_bytes()
    how = (
        f"{spec.samples_per_signal} samples × {len(spec.channels)} channels × "
        f"{4 if spec.sample_format == 'float32' else 8} bytes ({spec.sample_format}) per signal"
    )
    max_shard = getattr(limits, "max_shard_bytes", None)
    if max_shard is not None and est["shard"] > max_shard:
        n = min(spec.shard_size, spec.n_signals)
        signal_bytes = spec.estimated_shard_bytes(1) - _SHARD_OVERHEAD_BYTES
        fit = max(1, (max_shard - _SHARD_OVERHEAD_BYTES) // signal_bytes)
        raise LimitExceeded(
            f"a shard of {n} signals is about {est['shard']} bytes ({_size(est['shard'])}: {how}); a shard may "
            f"hold at most {max_shard} bytes (GEARCM_MAX_SHARD_BYTES); use shard_size <= {fit}"
        )
    max_job = getattr(limits, "max_job_bytes", None)
    if max_job is not None and est["job"] > max_job:
        raise LimitExceeded(
            f"the job's {spec.n_signals} signals are about {est['job']} bytes ({_size(est['job'])}: {how}); a job "
            f"may write at most {max_job} bytes (GEARCM_MAX_JOB_BYTES)"
        )
    return est


def state_counts(spec: DatasetSpec) -> dict[str, int]:
    """Exact number of signals per state: proportions times ``n_signals``, rounded by largest remainder."""
    raw = [(s, p * spec.n_signals) for s, p in spec.states]
    counts = {s: int(math.floor(x)) for s, x in raw}
    left = spec.n_signals - sum(counts.values())
    order = sorted(range(len(raw)), key=lambda k: (-(raw[k][1] - math.floor(raw[k][1])), k))
    for k in order[:left]:
        counts[raw[k][0]] += 1
    return counts


@lru_cache(maxsize=8)
def _state_table(seed: int, counts: tuple[int, ...]) -> np.ndarray:
    table = np.repeat(np.arange(len(STATES), dtype=np.int8), counts)
    np.random.default_rng([seed, int(table.size), 0x5354415445]).shuffle(table)  # "STATE"
    return table


@dataclass(frozen=True)
class SignalParameters:
    """The drawn parameters of one signal (spec units: mm, deg, r/min, N·m, dB)."""

    index: int
    state: str
    crack_length_mm: float
    crack_angle_deg: float
    wear_cycles: float
    speed_rpm: float
    torque_nm: float
    snr_db: float | None
    noise_seed: int

    @property
    def crack_length_m(self) -> float:
        """Crack length (m)."""
        return self.crack_length_mm * 1e-3

    def to_dict(self) -> dict[str, Any]:
        """The drawn parameters as the shards record them (``gearcm.signal.<i>`` metadata; crack in m)."""
        return {
            "index": self.index,
            "state": self.state,
            "crack_length_m": self.crack_length_m,
            "crack_angle_deg": self.crack_angle_deg,
            "wear_cycles": self.wear_cycles,
            "speed_rpm": self.speed_rpm,
            "torque_nm": self.torque_nm,
            "snr_db": self.snr_db,
            "noise_seed": self.noise_seed,
        }


def signal_parameters(spec: DatasetSpec, index: int) -> SignalParameters:
    """Parameters of signal ``index``, from ``(spec, index)`` alone."""
    if not 0 <= index < spec.n_signals:
        raise IndexError(f"signal {index} out of range [0, {spec.n_signals})")
    counts = state_counts(spec)
    state = STATES[int(_state_table(spec.seed, tuple(counts[s] for s in STATES))[index])]
    rng = np.random.default_rng([spec.seed, index])
    u = [float(x) for x in rng.random(6)]
    noise_seed = int(rng.integers(0, 2**63 - 1))
    cracked = state in ("cracked", "compound")
    worn = state in ("worn", "compound")
    snr = spec.snr_db[min(int(u[5] * len(spec.snr_db)), len(spec.snr_db) - 1)]
    return SignalParameters(
        index=index,
        state=state,
        crack_length_mm=spec.crack_length_mm.sample(u[0]) if cracked else 0.0,
        crack_angle_deg=spec.crack_angle_deg.sample(u[1]) if cracked else 0.0,
        wear_cycles=spec.wear_cycles.sample(u[2]) if worn else 0.0,
        speed_rpm=spec.speed_rpm.sample(u[3]),
        torque_nm=spec.torque_nm.sample(u[4]),
        snr_db=snr,
        noise_seed=noise_seed,
    )


def _build(base: simcore.Scenario, spec: DatasetSpec, p: SignalParameters) -> simcore.Scenario:
    inputs = ScenarioInputs(
        preset=spec.preset,
        speed_rpm=p.speed_rpm,
        torque_nm=p.torque_nm,
        crack_length_mm=p.crack_length_mm,
        crack_angle_deg=p.crack_angle_deg,
        wear_cycles=p.wear_cycles,
        duration_s=spec.duration_s,
        sample_rate_hz=spec.sample_rate_hz,
        snr_db=p.snr_db,
        seed=p.noise_seed,
    )
    return build_scenario(inputs, base)


@lru_cache(maxsize=16)
def _base(preset: str, gear: tuple, model: tuple) -> simcore.Scenario:
    return base_scenario(preset, gear=dict(gear), model=dict(model))


def scenario(spec: DatasetSpec, index: int) -> simcore.Scenario:
    """The simcore scenario of signal ``index``."""
    return _build(spec.base_scenario(), spec, signal_parameters(spec, index))
