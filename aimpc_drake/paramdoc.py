"""The parameter table of ``docs/parameters.md``, generated from ``aimpc_drake/params.py``.

Each dataclass field's default and the comment on its line (value's unit and reason) are read
from the source, so the docs cannot drift from the code (a test compares them).
"""

from __future__ import annotations

import inspect
from dataclasses import fields

from . import params

SECTIONS = [("vehicle", params.VehicleParams), ("road", params.RoadParams),
            ("ego_mpc", params.EgoMpcParams), ("nv_mpc", params.NvMpcParams),
            ("estimator", params.EstimatorParams), ("initial", params.InitialState),
            ("sim", params.SimParams), ("nv_driver", params.NvDriverParams),
            ("sumo", params.SumoParams),
            ("sweep", params.SweepSpace), ("sweep_stats", params.SweepStats)]


def _comments(cls) -> dict[str, str]:
    src_lines, start = inspect.getsourcelines(cls)
    out: dict[str, str] = {}
    last = None
    for line in src_lines:
        stripped = line.strip()
        if ":" in stripped and not stripped.startswith(("#", "def ", '"""', "@")) \
                and stripped.split(":")[0].isidentifier():
            last = stripped.split(":")[0]
            out[last] = stripped.split("#", 1)[1].strip() if "#" in stripped else ""
        elif stripped.startswith("#") and last is not None and line.startswith(" " * 30):
            out[last] += " " + stripped.lstrip("# ").strip()
        elif stripped.startswith("def "):
            break
    return out


def parameter_table() -> str:
    rows = ["| section.field | default | unit, source and reason |", "|---|---|---|"]
    for section, cls in SECTIONS:
        notes = _comments(cls)
        default = cls()
        for f in fields(cls):
            v = getattr(default, f.name)
            if isinstance(v, tuple):
                v = "(" + ", ".join(f"{x:.4g}" for x in v) + ")"
            rows.append(f"| `{section}.{f.name}` | {v} | {notes.get(f.name, '')} |")
    return "\n".join(rows)



HEADER = """# Parameters

Generated from `aimpc_drake/params.py` by `python -m aimpc_drake.paramdoc > docs/parameters.md`
(a test checks that this file is current).  "paper" marks values the paper gives; every other
value is open in the paper and chosen here once, with the reason on its line.  Scenario files
(`aimpc_drake/scenarios/*.yaml`) override only the NV's weights `nv_mpc.q` and the initial speeds,
as the paper's tables do.

"""


def document() -> str:
    return HEADER + parameter_table() + "\n"


if __name__ == "__main__":
    print(document(), end="")
