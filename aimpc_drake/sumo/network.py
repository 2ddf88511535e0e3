"""The ramp-merge network for SUMO, built from plain node/edge/connection files by netconvert.

Geometry (SUMO x = s - ego_s0, so SUMO's x is our longitudinal position relative to the ego's
start; lanes are ``road.lane_width_m`` wide, y = -(2.5 - l) w for our lateral position l):

    main_up   (2 lanes)  x = -500 .. -100 (ends at the ramp junction)
    ramp      (1 lane)   from (-250, -40) to the junction at x = -100
    merge     (3 lanes)  x = -100 .. ramp_end: lane 0 the acceleration lane, 1 right, 2 left
    main_down (2 lanes)  x = ramp_end .. 5000: lane 0 = our lane 1, lane 1 = our lane 2

The acceleration lane has no connection beyond ``ramp_end`` (it ends there, as our road does).
Junction corners are square (``radius=0``, ``--rectangular-lane-cut``), so the merge edge spans
exactly x = -100 .. ramp_end and main_down starts at ramp_end.

The network for the default road ships pre-built with the package (``ramp_merge.*.xml``);
``python -m aimpc_drake.sumo.network`` rebuilds it from the plain files it writes.  Another road
geometry is built on demand into a cache directory.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from ..params import RoadParams

PACKAGE_DIR = Path(__file__).parent
STEM = "ramp_merge"
MERGE_START_X_M = -100.0   # the ramp joins here (upstream of any start the scenarios use)
MAIN_START_X_M = -500.0
MAIN_END_X_M = 5000.0
SPEED_LIMIT_M_S = 36.0     # = vehicle.v_max_m_s: the network never limits speed
NETCONVERT_OPTIONS = ("--no-turnarounds", "true", "--offset.disable-normalization", "true",
                      "--rectangular-lane-cut", "true", "--default.junctions.radius", "0",
                      "--junctions.limit-turn-speed", "-1", "--no-warnings", "true")


def lane_y(l: float, road: RoadParams) -> float:
    """SUMO y [m] of the centre of lateral position ``l`` (lane units, 0 = acceleration lane)."""
    return -(2.5 - float(l)) * road.lane_width_m


def plain_files(ramp_end_x_m: float, lane_width_m: float) -> dict[str, str]:
    """The plain XML files (suffix -> text) of the network."""
    w = f"{lane_width_m:g}"
    nod = f"""<nodes>
  <node id="main_start" x="{MAIN_START_X_M:g}" y="0"/>
  <node id="ramp_start" x="{MERGE_START_X_M - 150:g}" y="-40"/>
  <node id="merge_start" x="{MERGE_START_X_M:g}" y="0" radius="0"/>
  <node id="ramp_end" x="{ramp_end_x_m:g}" y="0" radius="0"/>
  <node id="main_end" x="{MAIN_END_X_M:g}" y="0"/>
</nodes>
"""
    sp = f"{SPEED_LIMIT_M_S:g}"
    edg = f"""<edges>
  <edge id="main_up" from="main_start" to="merge_start" numLanes="2" speed="{sp}" width="{w}"/>
  <edge id="ramp" from="ramp_start" to="merge_start" numLanes="1" speed="{sp}" width="{w}"/>
  <edge id="merge" from="merge_start" to="ramp_end" numLanes="3" speed="{sp}" width="{w}"/>
  <edge id="main_down" from="ramp_end" to="main_end" numLanes="2" speed="{sp}" width="{w}"/>
</edges>
"""
    con = """<connections>
  <connection from="ramp" to="merge" fromLane="0" toLane="0"/>
  <connection from="main_up" to="merge" fromLane="0" toLane="1"/>
  <connection from="main_up" to="merge" fromLane="1" toLane="2"/>
  <connection from="merge" to="main_down" fromLane="1" toLane="0"/>
  <connection from="merge" to="main_down" fromLane="2" toLane="1"/>
</connections>
"""
    return {".nod.xml": nod, ".edg.xml": edg, ".con.xml": con}


def netconvert_binary() -> str:
    """Path of SUMO's netconvert (the eclipse-sumo wheel's, else one on PATH)."""
    try:
        import sumo  # the eclipse-sumo wheel

        exe = Path(sumo.SUMO_HOME) / "bin" / "netconvert"
        if exe.exists():
            return str(exe)
    except ImportError:
        pass
    exe = shutil.which("netconvert")
    if exe is None:
        raise ValueError("SUMO's netconvert is not installed: pip install -e \".[sumo]\"")
    return exe


def build(out_dir: Path, ramp_end_x_m: float, lane_width_m: float) -> Path:
    """Write the plain files into ``out_dir`` and run netconvert; returns the .net.xml path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = out_dir / STEM
    for suffix, text in plain_files(ramp_end_x_m, lane_width_m).items():
        Path(f"{stem}{suffix}").write_text(text)
    net = Path(f"{stem}.net.xml")
    cmd = [netconvert_binary(), "--node-files", f"{stem}.nod.xml", "--edge-files",
           f"{stem}.edg.xml", "--connection-files", f"{stem}.con.xml", "-o", str(net),
           *NETCONVERT_OPTIONS]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0 or not net.exists():
        raise RuntimeError(f"netconvert failed ({proc.returncode}): {proc.stderr.strip()[:500]}")
    return net


def _default_geometry(road: RoadParams) -> tuple[float, float]:
    return RoadParams().ramp_end_m, RoadParams().lane_width_m


def network_for(road: RoadParams, ego_s0_m: float = 0.0) -> Path:
    """The .net.xml for this road: the shipped one for the default geometry, else built once
    into ``$AIMPC_SUMO_CACHE`` (default: the system temp dir)."""
    geometry = (road.ramp_end_m - ego_s0_m, road.lane_width_m)
    if geometry == _default_geometry(road):
        shipped = PACKAGE_DIR / f"{STEM}.net.xml"
        if shipped.exists():
            return shipped
    key = hashlib.sha1(repr(geometry).encode()).hexdigest()[:12]
    cache = Path(os.environ.get("AIMPC_SUMO_CACHE", tempfile.gettempdir())) / f"aimpc_sumo_{key}"
    net = cache / f"{STEM}.net.xml"
    if not net.exists():
        build(cache, *geometry)
    return net


def main(argv=None) -> int:
    """Rebuild the shipped network from its plain files (``python -m aimpc_drake.sumo.network``)."""
    net = build(PACKAGE_DIR, *_default_geometry(RoadParams()))
    print(net)
    return 0


if __name__ == "__main__":
    sys.exit(main())
