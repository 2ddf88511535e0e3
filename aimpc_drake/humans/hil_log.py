"""Reader of the paper authors' human-in-the-loop logs (a person drives the NV in CARLA).

The logs are in the authors' repository ``autonomous-viranjan/Interactive-Motion-Planning``
(MIT licence), ``src/expt{1,2,3,4}/data/*.txt``; a user gets them with::

    git clone https://github.com/autonomous-viranjan/Interactive-Motion-Planning

and passes the checkout (or any directory holding ``expt1`` ... folders of ``.txt`` logs, or one
log file) to :func:`find_logs` / :func:`read_log` / ``aimpc humans --logs``.

**The file.**  One row per planner tick of the authors' ROS node (``ros::Rate(20)``: about 20 Hz of
wall-clock time), whitespace-separated numbers, the token ``11111`` between field groups, no
time column.  The first rows are placeholders written before CARLA's first message arrived: the
planner's initial values (ego ``0.1 0.1 0.1 1 0.1``, NV at ``s = 150`` with speed 0); they are
skipped (every row up to the last one in which the ego or the NV still holds its initial
value).  Six column layouts occur (:data:`LAYOUTS`), recognised by the field count and the
positions of the separators::

    ego s v a l r_l | plan s v a l r_l u_a u_l | NV ... | s_obs [| alphas] [| NV prediction]

with the NV group ``s v l`` (expt1) or ``s v a l`` (expt2-4).

**The time base.**  CARLA ran slower than real time: each NV state (one 0.05 s simulation tick,
:data:`TICK_S`) repeats on one to several consecutive rows.  The reader keeps one sample per NV
tick, the row on which a new NV state first appears (the ego's row at that moment), and puts the
ticks 0.05 s apart from ``t = 0`` at the first tick.  Rows on which the NV state does not change
carry no new information about it; a standing NV whose state repeats exactly is one tick.

**Conventions of this project** (``aimpc_drake.road``): ``s`` [m] is the position along the
road, in the authors' frame (their ``s = -(x - 85.235) cos(0.003895) - ...`` of CARLA's map,
unchanged: the truck stands at ``s_obs`` = 50 m or 70 m); the lane coordinate is this project's
``l = l_authors - 1``: 0 is the ego's lane (the one with the stopped truck, the analogue of the
acceleration lane, which "ends" at the truck) and 1 the NV's lane (``RoadParams.nv_lane``).
The authors' lanes are 3.6 m wide (this project's default 3.7 m).  The NV's logged acceleration
is CARLA's unsigned norm; the reader gives it the sign of the speed change (central difference
over the neighbouring ticks).  In expt1 the NV's acceleration was not logged; the reader takes
it from the speed differences, ``(v(k+1) - v(k-1)) / (2 TICK_S)``.

**Logged weights** (expt3/4): the authors' imputed NV weights ``(alpha_1, alpha_2)`` on a scale
of 100, the value of each row.  In expt3 they weigh (speed, acceleration) with v_ref = 10 m/s, in
expt4 (proximity to the ego, acceleration) (:data:`ALPHA_MEANING`).  They are the output of the
authors' imputer, not a measurement of the driver (``docs/humans.md``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..formulations.imputation import write_observation_csv

#: CARLA's simulation step of the logs [s] (the authors' ``fixed_delta_seconds``): one NV tick.
TICK_S = 0.05
SEPARATOR = 11111.0
#: The planner's initial values, written until CARLA's first messages arrive.
EGO_PLACEHOLDER = (0.1, 0.1, 0.1, 1.0, 0.1)
NV_PLACEHOLDER_S = 150.0


@dataclass(frozen=True)
class Layout:
    """One column layout: ``groups`` the sizes of the field groups between separators."""

    name: str
    groups: tuple[int, ...]
    nv_fields: str          # "svl" (expt1) or "sval"
    has_alphas: bool
    pred_fields: int        # size of the logged NV prediction group (0: none)

    @property
    def n_fields(self) -> int:
        return sum(self.groups) + len(self.groups) - 1

    def separator_columns(self) -> tuple[int, ...]:
        cols, c = [], 0
        for g in self.groups[:-1]:
            c += g
            cols.append(c)
            c += 1
        return tuple(cols)

    def group_start(self, i: int) -> int:
        return sum(self.groups[:i]) + i


#: The six layouts of the published logs, by field count.
LAYOUTS: dict[int, Layout] = {lay.n_fields: lay for lay in (
    Layout("ego|plan|nv(s,v,l)|s_obs", (5, 7, 3, 1), "svl", False, 0),
    Layout("ego|plan|nv(s,v,a,l)|s_obs", (5, 7, 4, 1), "sval", False, 0),
    Layout("ego|plan|nv(s,v,l)|s_obs|nv_pred(s)", (5, 7, 3, 1, 1), "svl", False, 1),
    Layout("ego|plan|nv(s,v,a,l)|s_obs|alphas", (5, 7, 4, 1, 2), "sval", True, 0),
    Layout("ego|plan|nv(s,v,a,l)|s_obs|nv_pred(s,v,a)", (5, 7, 4, 1, 3), "sval", False, 3),
    Layout("ego|plan|nv(s,v,a,l)|s_obs|alphas|nv_pred(s,v,a)", (5, 7, 4, 1, 2, 3), "sval",
           True, 3),
)}

#: What the two logged weights weigh, per experiment (the authors' imputer of that folder).
ALPHA_MEANING = {"expt3": ("speed", "acceleration"), "expt4": ("proximity", "acceleration"),
                 "expt5": ("proximity", "acceleration")}
EXPERIMENTS = ("expt1", "expt2", "expt3", "expt4")


def _ro(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class HilLog:
    """One human-in-the-loop run, one sample per NV tick (arrays read-only).

    Attributes:
        path: the file.
        experiment: ``expt1`` ... ``expt4`` (the folder), or None if the folder says nothing.
        name: the file's stem (``ae1``, ``log_ahead``, ...).
        layout: the recognised :class:`Layout`.
        t: (n,) tick times [s], ``TICK_S`` apart, 0 at the first tick.
        nv: (n, 3) NV ``[s m, v m/s, a m/s^2]`` (a signed, see the module docstring).
        nv_l: (n,) NV lane coordinate (this project's lanes: 1 is the NV's lane).
        ego: (n, 5) ego ``[s, v, a, l, r_l]`` at the tick's row (this project's lanes).
        truck_s: the stopped truck's position s_obs [m]: its first logged value other than the
            planner's initial 150 (None if the truck's position never arrived).
        alphas: (n, 2) logged weights at the tick's row, or None (layout without them).
        rows: (m, n_fields) every row of the file as read, placeholders included (the authors'
            imputer counted its windows from the first row).
        first_row: index (0-based) of the first row after the placeholders.
        tick_rows: (n,) row index (into ``rows``) of each tick.
        n_placeholder: rows skipped at the start.
    """

    path: Path
    experiment: str | None
    name: str
    layout: Layout
    t: np.ndarray
    nv: np.ndarray
    nv_l: np.ndarray
    ego: np.ndarray
    truck_s: float | None
    alphas: np.ndarray | None
    rows: np.ndarray
    first_row: int
    tick_rows: np.ndarray
    n_placeholder: int

    @property
    def alpha_meaning(self) -> tuple[str, str] | None:
        return ALPHA_MEANING.get(self.experiment or "") if self.alphas is not None else None

    @property
    def duration_s(self) -> float:
        return float(self.t[-1])

    def group(self, i: int) -> np.ndarray:
        """Field group ``i`` of :attr:`rows` (0 ego, 1 plan, 2 NV, 3 s_obs, ...)."""
        c = self.layout.group_start(i)
        return self.rows[:, c:c + self.layout.groups[i]]

    def write_csv(self, path: str | Path, start_s: float = 0.0) -> Path:
        """The NV's ticks from ``start_s`` on (and the ego's) as the CSV ``t,s,v,a,ego_s,ego_v,
        ego_l`` that ``aimpc impute`` reads and the ``replay`` NV driver follows (``t`` from
        0).  A recorded human NV drives a scenario with ``nv_driver: {model: replay,
        replay_csv: FILE}``."""
        keep = self.t >= start_s - 1e-9
        if not np.any(keep):
            raise ValueError(f"start_s = {start_s}: the run ends at {self.duration_s:g} s")
        t = self.t[keep] - self.t[keep][0]
        return write_observation_csv(path, t, self.nv[keep], self.ego[keep])

    def first_moving_s(self, v_min: float) -> float:
        """Time [s] at which the NV first reaches ``v_min`` (the end of the run if never)."""
        k = np.flatnonzero(self.nv[:, 1] >= v_min)
        return float(self.t[k[0]]) if k.size else self.duration_s


def _short(path) -> str:
    text = str(path)
    return text if len(text) <= 160 else "..." + text[-157:]


def _parse_rows(path: Path) -> np.ndarray:
    try:
        text = path.read_text(encoding="ascii")
    except UnicodeDecodeError:
        raise ValueError(f"{_short(path)}: not an ASCII text log") from None
    except OSError as exc:
        raise ValueError(f"{_short(path)}: cannot read ({exc.strerror or exc})") from None
    rows = []
    width = None
    for i, line in enumerate(text.splitlines()):
        tokens = line.split()
        if not tokens:
            continue
        try:
            vals = [float(x) for x in tokens]
        except ValueError:
            bad = next(x for x in tokens if not _is_float(x))
            raise ValueError(f"{_short(path)}: row {i + 1}: {bad[:40]!r} is not a number") from None
        if width is None:
            width = len(vals)
            if width not in LAYOUTS:
                raise ValueError(f"{_short(path)}: row {i + 1} has {width} fields; the known "
                                 f"layouts have {', '.join(map(str, sorted(LAYOUTS)))}")
        elif len(vals) != width:
            raise ValueError(f"{_short(path)}: row {i + 1} has {len(vals)} fields, the first "
                             f"row {width}")
        rows.append(vals)
    if not rows:
        raise ValueError(f"{_short(path)}: empty file, no log rows")
    arr = np.asarray(rows, dtype=float)
    if not np.all(np.isfinite(arr)):
        i = int(np.argmax(~np.all(np.isfinite(arr), axis=1)))
        raise ValueError(f"{_short(path)}: row {i + 1} holds a non-finite value")
    return arr


def _is_float(x: str) -> bool:
    try:
        float(x)
        return True
    except ValueError:
        return False


def _experiment_of(path: Path) -> str | None:
    for part in reversed(path.parts[:-1]):
        if re.fullmatch(r"expt[0-9]+", part):
            return part
    return None


def read_log(path: str | Path, experiment: str | None = None) -> HilLog:
    """Read one log file; ``ValueError`` (one line, naming the file and row) if it is not one.

    ``experiment``: ``expt1`` ... (default: the nearest ``exptN`` folder in the path); it only
    decides :attr:`HilLog.alpha_meaning`.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{_short(path)}: not a readable file")
    arr = _parse_rows(path)
    lay = LAYOUTS[arr.shape[1]]
    for c in lay.separator_columns():
        bad = arr[:, c] != SEPARATOR
        if np.any(bad):
            i = int(np.argmax(bad))
            raise ValueError(f"{_short(path)}: row {i + 1}, field {c + 1} = {arr[i, c]:g}: "
                             f"expected the separator 11111 of the {arr.shape[1]}-field layout "
                             f"{lay.name}")
    ego_c, nv_c, obs_c = 0, lay.group_start(2), lay.group_start(3)
    ego_ph = np.all(arr[:, :5] == np.asarray(EGO_PLACEHOLDER), axis=1)
    nv_ph = (arr[:, nv_c] == NV_PLACEHOLDER_S) & (arr[:, nv_c + 1] == 0.0)
    ph = np.flatnonzero(ego_ph | nv_ph)
    first = int(ph[-1]) + 1 if ph.size else 0
    if first >= arr.shape[0]:
        raise ValueError(f"{_short(path)}: all {arr.shape[0]} rows are placeholders (the NV or "
                         f"the ego never left its initial value)")
    rows = arr[first:]
    nv_raw = rows[:, nv_c:nv_c + lay.groups[2]]
    change = np.ones(rows.shape[0], dtype=bool)
    change[1:] = np.any(nv_raw[1:] != nv_raw[:-1], axis=1)
    tick_rows = np.flatnonzero(change) + first
    if tick_rows.size < 3:
        raise ValueError(f"{_short(path)}: only {tick_rows.size} NV tick(s) after the "
                         f"placeholders; a run needs at least 3")
    nvt = arr[tick_rows, nv_c:nv_c + lay.groups[2]]
    n = tick_rows.size
    t = TICK_S * np.arange(n)
    s, v = nvt[:, 0], nvt[:, 1]
    dv = np.gradient(v, TICK_S)
    if lay.nv_fields == "svl":
        a, l_nv = dv, nvt[:, 2]
    else:
        a, l_nv = np.abs(nvt[:, 2]) * np.where(dv < 0, -1.0, 1.0), nvt[:, 3]
    ego = arr[tick_rows, ego_c:ego_c + 5].copy()
    ego[:, 3] -= 1.0
    alphas = None
    if lay.has_alphas:
        c = lay.group_start(4)
        alphas = _ro(arr[tick_rows, c:c + 2])
    obs = rows[:, obs_c]
    real = obs[obs != NV_PLACEHOLDER_S]
    exp = experiment if experiment is not None else _experiment_of(path)
    return HilLog(path=path, experiment=exp, name=path.stem, layout=lay, t=_ro(t),
                  nv=_ro(np.column_stack([s, v, a])), nv_l=_ro(l_nv - 1.0), ego=_ro(ego),
                  truck_s=float(real[0]) if real.size else None, alphas=alphas, rows=_ro(arr),
                  first_row=first, tick_rows=_ro(tick_rows).astype(int), n_placeholder=first)


def find_logs(path: str | Path, experiments=None) -> dict[str, list[Path]]:
    """The log files under ``path``, by experiment folder (sorted by name).

    ``path``: a checkout of the authors' repository (``src/exptN/data/*.txt``), a directory of
    ``exptN`` folders of ``.txt`` files (``../shared/data/hil``), one ``exptN`` folder, or one
    file.  The planner-horizon dumps ``horizon*.txt`` are not logs and are left out.
    ``experiments``: names to keep (default all found).  ``ValueError`` if nothing is found or
    a requested experiment is missing.
    """
    root = Path(path)
    if not root.exists():
        raise ValueError(f"--logs {_short(root)}: no such file or directory")
    found: dict[str, list[Path]] = {}
    if root.is_file():
        found[_experiment_of(root.resolve()) or "logs"] = [root]
    else:
        def logs_in(d: Path) -> list[Path]:
            data = d / "data" if (d / "data").is_dir() else d
            return sorted(f for f in data.glob("*.txt") if not f.name.startswith("horizon"))

        if re.fullmatch(r"expt[0-9]+", root.name):
            files = logs_in(root)
            if files:
                found[root.name] = files
        for base in (root / "src", root):
            if found or not base.is_dir():
                continue
            for d in sorted(base.glob("expt*")):
                if re.fullmatch(r"expt[0-9]+", d.name) and d.is_dir() and logs_in(d):
                    found[d.name] = logs_in(d)
        if not found:
            files = sorted(f for f in root.glob("*.txt") if not f.name.startswith("horizon"))
            if files:
                found[_experiment_of(files[0].resolve()) or "logs"] = files
    if not found:
        raise ValueError(f"--logs {_short(root)}: no log files (expected src/exptN/data/*.txt "
                         f"of the authors' repository, exptN/*.txt, or .txt files)")
    if experiments:
        missing = [e for e in experiments if e not in found]
        if missing:
            raise ValueError(f"--experiments {','.join(missing)}: not under {_short(root)}; "
                             f"found {', '.join(sorted(found))}")
        found = {e: found[e] for e in experiments}
    return found
