"""Render the closed-loop diagram (Drake's Graphviz string) to SVG and PNG.

Two renderers, the same ``dot`` command line: the system's Graphviz ``dot`` where it is on the
PATH, else ``graphviz-pure`` (a self-contained Rust port of Graphviz 16.1.0 that ``pip install``
brings along as a core dependency; wheels for Linux x86-64/aarch64, macOS and Windows).  So
``aimpc diagram`` works after ``pip install -e .`` on a machine without system Graphviz.

Two views are written per method: ``closed_loop_{method}`` (every system of the diagram, loggers
included, full class names: what Drake built) and ``closed_loop_{method}_loop`` (the feedback loop
only: the loggers left out and class names without their module path, about 3.5:1, for a README).
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path

from ..diagram import build_closed_loop

RENDERERS = ("auto", "dot", "graphviz-pure")
FORMATS = ("svg", "png")
_NODE = re.compile(r"^(s\w+) \[shape=none.*?^>\];\n", re.S | re.M)


_EDGE = re.compile(r"^s(\d+):(\w+):(\w+) -> s(\d+):(\w+):(\w+)$")
_PORT = re.compile(r"([uy])(\d+)")


def canonical_dot(dot_src: str) -> str:
    """The same graph written the same way every time: Drake emits the edges in the order of an
    unordered map and numbers the systems by a process-wide counter, so the string of one
    diagram changes between runs (and between two builds in one process).  Here the diagram is
    numbered 0, the systems 1, 2, ... in the order Drake lists them (the order they were added)
    and the edges are sorted by (source system, port, destination system, port)."""
    lines = dot_src.split("\n")
    m = re.match(r"digraph _(\d+) \{", lines[0]) if lines else None
    if m:
        did = m.group(1)
        lines = [re.sub(rf"^(digraph _|subgraph cluster){did}(?!\d)", r"\g<1>0", ln)
                 for ln in lines]
    ids: dict[str, str] = {}
    for ln in lines:
        n = re.match(r"^s(\d+) \[", ln)
        if n:
            ids.setdefault(n.group(1), str(len(ids) + 1))
    out, edges = [], []

    def port_key(p):
        q = _PORT.fullmatch(p)
        return (q.group(1), int(q.group(2))) if q else (p, -1)

    def flush():
        edges.sort(key=lambda e: (int(e[0]), port_key(e[1]), int(e[3]), port_key(e[4])))
        out.extend(f"s{a}:{b}:{c} -> s{d}:{e}:{f}" for a, b, c, d, e, f in edges)
        edges.clear()

    for ln in lines:
        e = _EDGE.match(ln)
        if e:
            g = list(e.groups())
            g[0], g[3] = ids.get(g[0], g[0]), ids.get(g[3], g[3])
            edges.append(g)
            continue
        flush()
        out.append(re.sub(r"^s(\d+) \[", lambda n: f"s{ids[n.group(1)]} [", ln))
    flush()
    return "\n".join(out)


def free_feedback_ends(dot_src: str) -> str:
    """The feedback edges without compass points.

    Drake writes every edge from the east side of an output to the west side of an input
    (``s3:y0:e -> s1:u0:w``).  Left to right, an edge that closes a loop (the controller's
    command back into the plant) then has to go round its target and is routed outside the
    diagram's frame.  The back edges are found as Graphviz breaks cycles (depth first from each
    system in the order listed, an edge to a system on the stack is a back edge); only those lose
    their ``:e`` / ``:w``, so Graphviz may attach them on any side."""
    edges = [(m.group(1), m.group(4), m) for m in
             (_EDGE.match(ln) for ln in dot_src.split("\n")) if m]
    nodes = [n.group(1) for n in (re.match(r"^s(\d+) \[", ln) for ln in dot_src.split("\n"))
             if n]
    succ: dict[str, list] = {n: [] for n in nodes}
    for a, b, m in edges:
        succ.setdefault(a, []).append((b, m.group(0)))
    state: dict[str, int] = {}  # 1: on the stack, 2: done
    back: set[str] = set()

    def visit(n):
        state[n] = 1
        for b, line in succ.get(n, ()):
            if state.get(b) == 1:
                back.add(line)
            elif b not in state:
                visit(b)
        state[n] = 2

    for n in nodes:
        if n not in state:
            visit(n)
    return "\n".join(re.sub(r"^(s\d+:\w+):\w+ -> (s\d+:\w+):\w+$", r"\1 -> \2", ln)
                     if ln in back else ln for ln in dot_src.split("\n"))


def diagram_dot(diagram) -> str:
    """Drake's Graphviz string of ``diagram`` (depth 1: the LeafSystems), canonical
    (:func:`canonical_dot`): the same diagram gives the same string; the feedback edges are
    routed inside the frame (:func:`free_feedback_ends`)."""
    return free_feedback_ends(canonical_dot(diagram.GetGraphvizString(max_depth=1)))


def closed_loop_dot(scenario, method: str) -> str:
    """:func:`diagram_dot` of the closed loop of ``method``."""
    return diagram_dot(build_closed_loop(scenario, method).diagram)


def loop_only(dot_src: str) -> str:
    """The same graph without the loggers (``VectorLogSink``, ``AbstractLogger``,
    ``PlanRecorder``) and the edges into them, class names shortened to their last component."""
    logs = {m.group(1) for m in _NODE.finditer(dot_src)
            if re.search(r"<B>[^<]*(LogSink|Logger|Recorder)[^<]*</B>", m.group(0))}
    out = _NODE.sub(lambda m: "" if m.group(1) in logs else m.group(0), dot_src)
    lines = [ln for ln in out.split("\n")
             if not ("->" in ln and ln.split("->")[1].strip().split(":")[0] in logs)]
    return re.sub(r"<B>aimpc_drake\.[\w.]*\.(\w+?)(_\[float\])?</B>", r"<B>\1</B>",
                  "\n".join(lines))


def _graphviz_pure() -> str | None:
    """The ``graphviz-pure`` executable: on the PATH, or next to this interpreter (a venv that
    was not activated)."""
    found = shutil.which("graphviz-pure")
    if found:
        return found
    exe = "graphviz-pure.exe" if sys.platform == "win32" else "graphviz-pure"
    for d in (sysconfig.get_path("scripts"), str(Path(sys.executable).parent)):
        p = Path(d) / exe
        if p.is_file():
            return str(p)
    return None


def find_renderer(prefer: str = "auto") -> tuple[str, str]:
    """``(name, executable)`` of the renderer to use; ``ValueError`` (one line) if none is."""
    if prefer not in RENDERERS:
        raise ValueError(f"--renderer {prefer!r}: allowed {', '.join(RENDERERS)}")
    if prefer in ("auto", "dot"):
        dot = shutil.which("dot")
        if dot:
            return "dot", dot
        if prefer == "dot":
            raise ValueError("--renderer dot: Graphviz 'dot' is not on the PATH (use --renderer "
                             "auto or graphviz-pure)")
    gp = _graphviz_pure()
    if gp:
        return "graphviz-pure", gp
    raise ValueError("no Graphviz renderer: neither 'dot' nor 'graphviz-pure' is installed "
                     "(pip install graphviz-pure, a dependency of aimpc-drake)")


def render(dot_src: str, path: str | Path, fmt: str, executable: str,
           timeout_s: float = 120.0) -> Path:
    """Run ``executable -T{fmt}`` on ``dot_src``, writing ``path``; ``OSError`` on failure."""
    if fmt not in FORMATS:
        raise ValueError(f"format {fmt!r}: allowed {', '.join(FORMATS)}")
    path = Path(path)
    r = subprocess.run([executable, f"-T{fmt}", "-o", str(path)], input=dot_src.encode(),
                       capture_output=True, timeout=timeout_s)
    if r.returncode != 0 or not path.is_file():
        msg = r.stderr.decode(errors="replace").strip().splitlines()
        raise OSError(f"{Path(executable).name} -T{fmt} failed (status {r.returncode})"
                      + (f": {msg[-1][:200]}" if msg else ""))
    return path


def svg(dot_src: str, renderer: str = "auto") -> str:
    """The SVG text of ``dot_src`` by the renderer :func:`find_renderer` picks (for a notebook:
    ``IPython.display.SVG(svg(diagram_dot(loop.diagram)))``)."""
    _, exe = find_renderer(renderer)
    with tempfile.TemporaryDirectory() as tmp:
        return render(dot_src, Path(tmp) / "diagram.svg", "svg", exe).read_text()


def write_diagrams(scenario, methods, out_dir: str | Path, renderer: str = "auto"
                   ) -> tuple[str, list[Path]]:
    """Write ``.dot``, ``.svg`` and ``.png`` of both views for each method into ``out_dir``.
    Returns ``(renderer used, paths)``."""
    renderer_name, exe = find_renderer(renderer)
    out = Path(out_dir)
    written: list[Path] = []
    for method in methods:
        full = closed_loop_dot(scenario, method)
        name = method.replace(":", "_").replace(",", "_")  # fixed:QS,QV,QA -> a file name
        if scenario.n_nv > 1:   # K NVs: the scenario in the name, e.g.
            name = f"{scenario.name}_{name}"   # closed_loop_platoon_aimpc (K = 1: the paper's)
        for stem, src in ((f"closed_loop_{name}", full),
                          (f"closed_loop_{name}_loop", loop_only(full))):
            dot_path = out / f"{stem}.dot"
            dot_path.write_text(src)
            written.append(dot_path)
            for fmt in FORMATS:
                written.append(render(src, out / f"{stem}.{fmt}", fmt, exe))
    return renderer_name, written
