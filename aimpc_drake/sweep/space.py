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

Two kinds of dimension are not scenario fields (:data:`POINT_DIMENSIONS`): ``scenario`` (the
base of each point, instead of ``base:``: ``scenario: [A, gap, platoon, my.yaml]``) and the NV
count ``n_nv`` (with ``nv_spacing`` [m] and ``nv_speed_delta`` [m/s]): a point with ``n_nv: K``
has NV 1 as its scenario says and NVs 2..K placed by :func:`place_nvs`, the rule of
:class:`SweepSpace` (a platoon behind NV 1 in the target lane), replacing a base's own NVs 2..K.
``nv_offset``, ``nv_speed`` and ``nv_weights`` always mean NV 1 (on a K-NV base too: they move
NV 1, whose fields are also ``nvs[0]``); with ``n_nv`` the platoon moves with NV 1 and takes its
weights.  A random sample (``--samples``) draws only admissible platoons: each NV can stop
behind the one ahead if that brakes at u_min from the start (``aimpc_drake.following``; a failing
spacing and speed are redrawn), so no start makes a rear-end possible.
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

from ..params import (NV1_ALIASES, NV_COUNT_RANGE, ContingencyParams, FaultParams, NvMpcParams, Scenario, SweepSpace,
                      StrictLoader, VehicleParams, short_repr, switch_to_dict, yaml_message,
                      load_scenario, scenario_from_dict)
from ..following import admissible_start

#: Redraws of one NV's (spacing, speed) before a random sample is given up (an admissible start
#: exists for every speed at the largest spacings of the default ranges).
ADMISSIBLE_TRIES = 200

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
# Point dimensions that are not scenario fields: the base scenario, and the K-NV rule's inputs.
SCENARIO_DIM = "scenario"
NV_DIMS = ("n_nv", "nv_spacing", "nv_speed_delta", "nvs_q")
POINT_DIMENSIONS = (SCENARIO_DIM, *NV_DIMS)
# NV 1's single-NV spelling as dimension names -> its ``nvs[0]`` fields (params.NV1_ALIASES).
NV1_FIELDS = {f"{sec}.{alias}": name for (sec, alias), name in NV1_ALIASES.items()}


def scenario_to_dict(sc: Scenario) -> dict[str, Any]:
    """The YAML form of a scenario (inverse of :func:`scenario_from_dict`).  NV 1 is written in
    its single-NV spelling (:data:`~aimpc_drake.params.NV1_ALIASES`: ``initial.nv_offset_m``,
    ...), which the sweep's dimensions name; K > 1 NVs (or one in the left lane) also as the
    ``nvs`` list, NV 1 equal in both places."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(sc):
        value = getattr(sc, f.name)
        if f.name == "nv_switch":   # NV 1's switch; a scenario without one has no key
            if value is not None:
                out[f.name] = switch_to_dict(value)
        elif f.name == "contingency" and value == ContingencyParams():
            pass   # the default section has no key, as in the scenario files
        elif isinstance(value, FaultParams):
            faults = {k: {"rate": s.rate, "seed": s.seed} for k, s in value.specs.items()}
            faults["obs_noise_sigma"] = list(value.obs_noise_sigma)
            out[f.name] = faults
        elif dataclasses.is_dataclass(value):
            out[f.name] = {k: (list(v) if isinstance(v, tuple) else v)
                           for k, v in dataclasses.asdict(value).items()}
        elif isinstance(value, Mapping):
            out[f.name] = dict(value)
        elif f.name == "nvs":   # a switch in its YAML form; none: no key
            single = (len(value) == 1 and value[0].lane == sc.road.nv_lane
                      and value[0].model is None)
            out[f.name] = [] if single else [
                {**{k: (list(v) if isinstance(v, tuple) else v)
                    for k, v in dataclasses.asdict(n).items() if k != "switch"},
                 **({} if n.switch is None else {"switch": switch_to_dict(n.switch)})}
                for n in value]
            if single and value[0].switch is not None:
                out["nv_switch"] = switch_to_dict(value[0].switch)
        else:
            out[f.name] = value
    nv1 = sc.nvs[0]
    for (sec, alias), name in NV1_ALIASES.items():
        v = getattr(nv1, name)
        out[sec][alias] = list(v) if isinstance(v, tuple) else v
    return out


def scenario_hash(data: Mapping[str, Any]) -> str:
    """A short content hash of a scenario mapping (labels excluded)."""
    body = {k: v for k, v in data.items() if k not in ("name", "description", "paper_result")}
    return hashlib.sha256(json.dumps(body, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _set(data: dict, path: str, value: Any) -> None:
    path = ALIASES.get(path, path)
    if path in NV1_FIELDS and data.get("nvs"):
        data["nvs"][0][NV1_FIELDS[path]] = value   # a K-NV scenario: NV 1 moves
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


def place_nvs(data: dict, k: int, spacing_m, speed_delta_m_s, weights=None) -> None:
    """Set ``data["nvs"]`` to K NVs: NV 1 from the single-NV fields, NVs 2..K in NV 1's lane
    behind it, NV i ``spacing_m[i-2]`` behind NV i-1 at NV 1's speed plus
    ``speed_delta_m_s[i-2]`` (clipped to [0, the admissible envelope]), with ``weights[i-2]``
    (default NV 1's) and NV 1's reference speed (:class:`SweepSpace`).  A scalar spacing or
    spread is the same for every NV; K = 1 leaves the single NV (no ``nvs``)."""
    if k == 1:
        data["nvs"] = []
        return
    ini, mpc, road = data["initial"], data["nv_mpc"], data.get("road") or {}
    vmax = scenario_from_dict({**data, "nvs": []}).vehicle.v_admissible_max()
    nv1 = {"lane": road.get("nv_lane", 1), "offset_m": ini["nv_offset_m"],
           "v0_m_s": ini["nv_v0_m_s"], "q": list(mpc["q"]), "v_ref_m_s": mpc["v_ref_m_s"]}

    def nth(x, i):
        return x[i] if isinstance(x, (list, tuple)) else x

    nvs, s = [nv1], float(nv1["offset_m"])
    for i in range(k - 1):
        s -= float(nth(spacing_m, i))
        v = min(max(float(nv1["v0_m_s"]) + float(nth(speed_delta_m_s, i)), 0.0), vmax)
        nvs.append({"lane": nv1["lane"], "offset_m": round(s, 4), "v0_m_s": round(v, 4),
                    "q": list(weights[i]) if weights is not None else list(nv1["q"]),
                    "v_ref_m_s": nv1["v_ref_m_s"]})
    data["nvs"] = nvs


def materialize(base: Mapping[str, Any], point: Mapping[str, Any],
                space: SweepSpace) -> dict[str, Any]:
    """A point's scenario mapping: ``base`` with the point's field overrides, then (``n_nv``)
    its NVs 2..K placed by :func:`place_nvs` (grid defaults: the ranges' midpoints)."""
    fields_ = {k: v for k, v in point.items() if k not in POINT_DIMENSIONS}
    data = apply(base, fields_)
    if "n_nv" in point:
        place_nvs(data, int(point["n_nv"]),
                  point.get("nv_spacing", space.grid_nv_spacing_m()),
                  point.get("nv_speed_delta", space.grid_nv_speed_delta_m_s()),
                  point.get("nvs_q"))
    return data


def n_nv_of(data: Mapping[str, Any]) -> int:
    """K of a scenario mapping."""
    return max(1, len(data.get("nvs") or ()))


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


def _point_axis(name: str, values: list) -> list:
    """Check the values of a point dimension (one-line errors naming the key)."""
    lo, hi = NV_COUNT_RANGE
    out = []
    for v in values:
        if name == SCENARIO_DIM:
            if not isinstance(v, str) or not v:
                raise ValueError(f"grid.scenario: a list of built-in scenario names or YAML "
                                 f"files, got {short_repr(v)}")
            out.append(v)
            continue
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
        if name == "n_nv":
            if not (ok and float(v).is_integer() and lo <= v <= hi):
                raise ValueError(f"grid.n_nv: allowed integers {lo} to {hi} (the number of "
                                 f"NVs), got {short_repr(v)}")
            v = int(v)
        elif name == "nv_spacing":
            if not (ok and v > 0):
                raise ValueError(f"grid.nv_spacing: allowed numbers > 0 m, got {short_repr(v)}")
        elif name == "nv_speed_delta":
            if not ok:
                raise ValueError(f"grid.nv_speed_delta: allowed finite numbers [m/s], got "
                                 f"{short_repr(v)}")
        else:
            raise ValueError(f"grid.{name}: not a grid dimension (NV 2..K weights are NV 1's "
                             f"in a grid)")
        out.append(float(v) if name != "n_nv" else v)
    return out


def _load_base(name: str, where: str) -> dict[str, Any]:
    try:
        return scenario_to_dict(load_scenario(name))
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None


def load_grid(path: str | Path) -> tuple[dict[str | None, dict], list[dict[str, Any]], dict]:
    """Read a grid file -> ({base name: base mapping}, [overrides per point], the file's spec).

    A point's base is ``bases[point.get("scenario")]`` (no ``scenario`` dimension: key None,
    the file's ``base:`` or the defaults)."""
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
    fixed = spec.get("set") or {}
    if not isinstance(fixed, Mapping):
        raise ValueError(f"--grid {p}: 'set:' must be a mapping dimension -> value")
    names = [str(k) for k in spec["grid"]]
    if SCENARIO_DIM in names and spec.get("base") is not None:
        raise ValueError(f"--grid {p}: give the base scenario once, as 'base:' or as the grid "
                         f"dimension 'scenario:', not both")
    if SCENARIO_DIM in fixed:
        raise ValueError(f"--grid {p}: set.scenario: give a fixed base scenario as 'base:'")
    fixed_point = {str(k): v for k, v in fixed.items() if str(k) in NV_DIMS}
    fixed_fields = {str(k): v for k, v in fixed.items() if str(k) not in NV_DIMS}
    for k, v in fixed_point.items():
        fixed_point[k] = _point_axis(k, [v])[0]
    axes = [_point_axis(n, _axis(n, spec["grid"][n])) if n in POINT_DIMENSIONS
            else _axis(n, spec["grid"][n]) for n in names]
    given = set(names) | set(fixed_point)
    for extra in ("nv_spacing", "nv_speed_delta"):
        if extra in given and "n_nv" not in given:
            raise ValueError(f"--grid {p}: {extra} places NVs 2..K: give n_nv too (grid or set)")
    total = math.prod(len(a) for a in axes)
    if total > MAX_POINTS:
        raise ValueError(f"--grid {p}: {total} points; allowed at most {MAX_POINTS}")
    if SCENARIO_DIM in names:
        bases = {n: apply(_load_base(n, "grid.scenario"), fixed_fields)
                 for n in axes[names.index(SCENARIO_DIM)]}
    else:
        base_sc = (_load_base(spec["base"], "base") if spec.get("base") is not None
                   else scenario_to_dict(Scenario()))
        bases = {None: apply(base_sc, fixed_fields)}
    points = [{**fixed_point, **dict(zip(names, combo))} for combo in itertools.product(*axes)]
    return bases, points, {"grid": {n: a for n, a in zip(names, axes)}, "set": dict(fixed),
                           "base": spec.get("base")}


def random_overrides(space: SweepSpace, seed: int, index: int) -> dict[str, Any]:
    """Sample ``index`` of the random study ``seed``: the same whatever the number of samples,
    so a longer study with the same seed extends a shorter one."""
    rng = np.random.default_rng([int(seed), int(index)])
    weights = space.weight_points()
    q = weights[int(rng.integers(len(weights)))]
    out: dict[str, Any] = {
        "initial.ego_v0_m_s": round(float(rng.uniform(*space.ego_v0_m_s)), 4),
        "initial.nv_v0_m_s": round(float(rng.uniform(*space.nv_v0_m_s)), 4),
        "initial.nv_offset_m": round(float(rng.uniform(*space.nv_offset_m)), 4),
        "nv_mpc.q": [round(w, 12) for w in q],
    }
    lo, hi = space.n_nv
    if (lo, hi) == (1, 1):
        return out   # the single-NV study: nothing more drawn
    k = int(rng.integers(lo, hi + 1))
    # NVs 2..hi drawn always (then cut to K), so NV 2 of sample i is the same for every K.
    # Only starts from which each NV can stop behind the one ahead if that brakes at u_min
    # (aimpc_drake.following, the default vehicle): a (spacing, speed) that fails is redrawn.
    veh, nv_mpc = VehicleParams(), NvMpcParams()
    vmax = veh.v_admissible_max()
    spacing = veh.length_m + nv_mpc.follow_gap_m
    draws, v_ahead = [], float(out["initial.nv_v0_m_s"])
    for _ in range(hi - 1):
        for _try in range(ADMISSIBLE_TRIES):
            gap = round(float(rng.uniform(*space.nv_spacing_m)), 4)
            dv = round(float(rng.uniform(*space.nv_speed_delta_m_s)), 4)
            v = min(max(float(out["initial.nv_v0_m_s"]) + dv, 0.0), vmax)
            if admissible_start(gap, v, v_ahead, veh, nv_mpc.dt_s, spacing):
                break
        else:
            raise ValueError(f"sweep: no admissible NV start in {ADMISSIBLE_TRIES} draws "
                             f"(sample {index}); widen sweep.nv_spacing_m")
        draws.append((gap, dv, [round(w, 12) for w in weights[int(rng.integers(len(weights)))]]))
        v_ahead = v
    draws = draws[:k - 1]
    out["n_nv"] = k
    if k > 1:
        out["nv_spacing"] = [d[0] for d in draws]
        out["nv_speed_delta"] = [d[1] for d in draws]
        out["nvs_q"] = [d[2] for d in draws]
    return out


def build_scenarios(*, grid: str | Path | None = None, samples: int | None = None,
                    seed: int = 0, base: str | None = None, space: SweepSpace | None = None,
                    duration_s: float | None = None) -> tuple[list[dict], dict]:
    """The sweep's scenarios -> ([{scenario_id, index, seed, overrides, scenario, hash}], spec).

    Exactly one of ``grid`` and ``samples``.  Every scenario is validated here."""
    if (grid is None) == (samples is None):
        raise ValueError("give exactly one of --grid FILE.yaml and --samples N")
    space = space or SweepSpace()
    if grid is not None:
        bases, points, spec = load_grid(grid)
        kind, prefix = "grid", "g"
        if space != SweepSpace():
            spec["space"] = space.spec()
    else:
        if not (isinstance(samples, int) and 1 <= samples <= MAX_POINTS):
            raise ValueError(f"--samples {samples!r}: allowed an integer in [1, {MAX_POINTS}]")
        if not (isinstance(seed, int) and 0 <= seed < 2**63):
            raise ValueError(f"--seed {seed!r}: allowed an integer >= 0")
        base_sc = (_load_base(base, "--base") if base is not None
                   else scenario_to_dict(Scenario(name="random")))
        bases = {None: base_sc}
        points = [random_overrides(space, seed, i) for i in range(samples)]
        spec = {"samples": samples, "seed": seed, "base": base, "space": space.spec()}
        kind, prefix = "random", f"s{seed}-"
    if duration_s is not None:
        bases = {k: apply(b, {"sim.duration_s": duration_s}) for k, b in bases.items()}
        spec["duration_s"] = duration_s
    default_base = spec.get("base")
    out = []
    for i, ov in enumerate(points):
        where = f"scenario {i} ({', '.join(f'{k}={short_repr(v)}' for k, v in ov.items())})"
        name = ov.get(SCENARIO_DIM)
        try:
            data = materialize(bases[name], ov, space)
        except (ValueError, TypeError) as exc:
            raise ValueError(f"{where}: {exc}") from None
        data["name"] = f"{prefix}{i}"
        validate(data, where)
        out.append({"scenario_id": f"{prefix}{i}", "index": i,
                    "seed": seed if kind == "random" else None,
                    "base_scenario": name if name is not None else default_base,
                    "overrides": ov, "scenario": data, "hash": scenario_hash(data)})
    spec["kind"] = kind
    return out, spec
