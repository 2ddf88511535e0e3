"""The scenarios of a sweep: a grid from YAML, or seeded random samples over :class:`SweepSpace`.

A scenario travels to the workers as a plain mapping (the YAML form that
:func:`~aimpc_drake.params.scenario_from_dict` reads), never as a Drake or pickled Python object.
Any scenario field is a sweep dimension, named ``section.field`` (``initial.nv_offset_m``,
``road.ramp_end_m``, ``nv_mpc.q``, or a section another module adds later) or by a short alias
(:data:`ALIASES`).  Every scenario is validated before the first run, so bad input stops the sweep
at once with one line.

Grid file::

    base: A                      # optional: built-in scenario or YAML file (default: defaults)
    grid:                        # the Cartesian product of these lists
      ego_speed: [8, 10, 12]
      nv_speed: {start: 8, stop: 14, num: 4}     # or {start, stop, step}
      nv_offset: {start: -10, stop: 10, step: 5}
      nv_weights: [[0, 1, 0], [0, 0, 1]]
      road.ramp_end_m: [80, 95]
    set:                         # optional: fixed overrides for every point
      sim.duration_s: 8.0
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from ..params import (FaultParams, Scenario, SweepSpace, StrictLoader, short_repr, yaml_message,
                      load_scenario, scenario_from_dict)

ALIASES = {
    "ego_speed": "initial.ego_v0_m_s",
    "nv_speed": "initial.nv_v0_m_s",
    "nv_offset": "initial.nv_offset_m",
    "offset": "initial.nv_offset_m",
    "nv_weights": "nv_mpc.q",
    "ramp_end": "road.ramp_end_m",
    "ramp_length": "road.ramp_end_m",
    "duration": "sim.duration_s",
}
MAX_POINTS = 1_000_000  # a grid larger than this is refused before anything is built


def scenario_to_dict(sc: Scenario) -> dict[str, Any]:
    """The YAML form of a scenario (inverse of :func:`scenario_from_dict`)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(sc):
        value = getattr(sc, f.name)
        if isinstance(value, FaultParams):
            faults = {k: {"rate": s.rate, "seed": s.seed} for k, s in value.specs.items()}
            faults["obs_noise_sigma"] = list(value.obs_noise_sigma)
            out[f.name] = faults
        elif dataclasses.is_dataclass(value):
            out[f.name] = {k: (list(v) if isinstance(v, tuple) else v)
                           for k, v in dataclasses.asdict(value).items()}
        elif isinstance(value, Mapping):
            out[f.name] = dict(value)
        elif f.name == "nvs":   # K NVs: a list of NV mappings (empty: the single NV)
            out[f.name] = [{k: (list(v) if isinstance(v, tuple) else v)
                            for k, v in dataclasses.asdict(n).items()} for n in value]
        else:
            out[f.name] = value
    return out


def scenario_hash(data: Mapping[str, Any]) -> str:
    """A short content hash of a scenario mapping (labels excluded)."""
    body = {k: v for k, v in data.items() if k not in ("name", "description", "paper_result")}
    return hashlib.sha256(json.dumps(body, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _set(data: dict, path: str, value: Any) -> None:
    path = ALIASES.get(path, path)
    parts = path.split(".")
    if len(parts) > 2 or not all(parts):
        raise ValueError(f"sweep dimension {short_repr(path)}: expected 'section.field', a top-level "
                         f"key or one of {', '.join(ALIASES)}")
    if len(parts) == 1:
        data[parts[0]] = value
        return
    section = data.get(parts[0])
    if section is None:
        section = data[parts[0]] = {}
    if not isinstance(section, dict):
        raise ValueError(f"sweep dimension {path!r}: {parts[0]!r} is not a section")
    section[parts[1]] = value


def apply(base: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of the scenario mapping ``base`` with ``overrides`` (dimension -> value) set."""
    data = json.loads(json.dumps(base))
    for path, value in overrides.items():
        _set(data, str(path), value)
    return data


def validate(data: Mapping[str, Any], where: str) -> Scenario:
    try:
        return scenario_from_dict(data)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{where}: {exc}") from None


def _axis(name: str, spec: Any) -> list:
    if isinstance(spec, Mapping):
        keys = set(spec)
        try:
            start, stop = float(spec["start"]), float(spec["stop"])
            if keys == {"start", "stop", "num"}:
                num = spec["num"]
                if not (isinstance(num, int) and not isinstance(num, bool) and num >= 1):
                    raise ValueError
                vals = np.linspace(start, stop, num)
            elif keys == {"start", "stop", "step"}:
                step = float(spec["step"])
                if not (math.isfinite(step) and step > 0 and math.isfinite(start)
                        and math.isfinite(stop) and (stop - start) / step < MAX_POINTS):
                    raise ValueError
                vals = np.arange(start, stop + 0.5 * step, step)
            else:
                raise ValueError
        except (KeyError, ValueError, TypeError):
            raise ValueError(f"grid.{name}: a list of values, {{start, stop, num}} or "
                             f"{{start, stop, step}} with finite numbers (step > 0, num >= 1)"
                             ) from None
        return [round(float(v), 12) for v in vals]
    if isinstance(spec, list) and spec:
        return list(spec)
    raise ValueError(f"grid.{name}: a non-empty list of values, {{start, stop, num}} or "
                     f"{{start, stop, step}}, got {short_repr(spec)}")


def load_grid(path: str | Path) -> tuple[dict[str, Any], list[dict[str, Any]], dict]:
    """Read a grid file -> (base mapping, [overrides per point], the file's spec)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
        spec = yaml.load(text, Loader=StrictLoader)
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"--grid {short_repr(str(path))}: cannot read the file ({exc})") from None
    except yaml.YAMLError as exc:
        raise ValueError(f"--grid {p}: not valid YAML: {yaml_message(exc)}") from None
    if not isinstance(spec, Mapping) or not isinstance(spec.get("grid"), Mapping) \
            or not spec["grid"]:
        raise ValueError(f"--grid {p}: expected a mapping with a non-empty 'grid:' mapping "
                         f"(dimension -> values)")
    unknown = sorted(set(map(str, spec)) - {"base", "grid", "set"})
    if unknown:
        raise ValueError(f"--grid {p}: unknown key(s) {', '.join(unknown)}; allowed: base, grid, "
                         f"set")
    base_sc = load_scenario(spec["base"]) if spec.get("base") is not None else Scenario()
    base = scenario_to_dict(base_sc)
    fixed = spec.get("set") or {}
    if not isinstance(fixed, Mapping):
        raise ValueError(f"--grid {p}: 'set:' must be a mapping dimension -> value")
    base = apply(base, fixed)
    names = [str(k) for k in spec["grid"]]
    axes = [_axis(n, spec["grid"][n]) for n in names]
    total = math.prod(len(a) for a in axes)
    if total > MAX_POINTS:
        raise ValueError(f"--grid {p}: {total} points; allowed at most {MAX_POINTS}")
    points = [dict(zip(names, combo)) for combo in itertools.product(*axes)]
    return base, points, {"grid": {n: a for n, a in zip(names, axes)}, "set": dict(fixed),
                          "base": spec.get("base")}


def random_overrides(space: SweepSpace, seed: int, index: int) -> dict[str, Any]:
    """Sample ``index`` of the random study ``seed``: the same whatever the number of samples,
    so a longer study with the same seed extends a shorter one."""
    rng = np.random.default_rng([int(seed), int(index)])
    weights = space.weight_points()
    q = weights[int(rng.integers(len(weights)))]
    return {
        "initial.ego_v0_m_s": round(float(rng.uniform(*space.ego_v0_m_s)), 4),
        "initial.nv_v0_m_s": round(float(rng.uniform(*space.nv_v0_m_s)), 4),
        "initial.nv_offset_m": round(float(rng.uniform(*space.nv_offset_m)), 4),
        "nv_mpc.q": [round(w, 12) for w in q],
    }


def build_scenarios(*, grid: str | Path | None = None, samples: int | None = None,
                    seed: int = 0, base: str | None = None, space: SweepSpace | None = None,
                    duration_s: float | None = None) -> tuple[list[dict], dict]:
    """The sweep's scenarios -> ([{scenario_id, index, seed, overrides, scenario, hash}], spec).

    Exactly one of ``grid`` and ``samples``.  Every scenario is validated here."""
    if (grid is None) == (samples is None):
        raise ValueError("give exactly one of --grid FILE.yaml and --samples N")
    if grid is not None:
        base_map, points, spec = load_grid(grid)
        kind, prefix = "grid", "g"
    else:
        if not (isinstance(samples, int) and 1 <= samples <= MAX_POINTS):
            raise ValueError(f"--samples {samples!r}: allowed an integer in [1, {MAX_POINTS}]")
        if not (isinstance(seed, int) and 0 <= seed < 2**63):
            raise ValueError(f"--seed {seed!r}: allowed an integer >= 0")
        space = space or SweepSpace()
        base_sc = load_scenario(base) if base is not None else Scenario(name="random")
        base_map = scenario_to_dict(base_sc)
        points = [random_overrides(space, seed, i) for i in range(samples)]
        spec = {"samples": samples, "seed": seed, "base": base,
                "space": dataclasses.asdict(space)}
        kind, prefix = "random", f"s{seed}-"
    if duration_s is not None:
        base_map = apply(base_map, {"sim.duration_s": duration_s})
        spec["duration_s"] = duration_s
    out = []
    for i, ov in enumerate(points):
        data = apply(base_map, ov)
        data["name"] = f"{prefix}{i}"
        validate(data, f"scenario {i} ({', '.join(f'{k}={short_repr(v)}' for k, v in ov.items())})")
        out.append({"scenario_id": f"{prefix}{i}", "index": i,
                    "seed": seed if kind == "random" else None,
                    "overrides": ov, "scenario": data, "hash": scenario_hash(data)})
    spec["kind"] = kind
    return out, spec
