"""``aimpc diagram``: render the closed-loop diagram (Graphviz)."""

from __future__ import annotations

import shutil
import subprocess
import sys

from ..diagram import build_closed_loop
from ..params import load_scenario
from ._common import METHOD_HELP, method_arg, prepare_out_dir


def cmd_diagram(args) -> int:
    sc = load_scenario(args.scenario)
    out = prepare_out_dir(args.out)
    loop = build_closed_loop(sc, args.method)
    dot_src = loop.diagram.GetGraphvizString(max_depth=1)
    stem = out / f"closed_loop_{args.method.replace(':', '_').replace(',', '_')}"
    stem.with_suffix(".dot").write_text(dot_src)
    written = [stem.with_suffix(".dot")]
    dot = shutil.which("dot")
    if dot is None:
        print(f"wrote {written[0]}; Graphviz 'dot' is not installed, so no SVG/PNG "
              "(install graphviz, e.g. apt-get install graphviz)", file=sys.stderr)
        return 1
    for fmt in ("svg", "png"):
        path = stem.with_suffix(f".{fmt}")
        subprocess.run([dot, f"-T{fmt}", "-o", str(path)], input=dot_src.encode(), check=True)
        written.append(path)
    print("\n".join(str(p) for p in written))
    return 0


def add_parser(sub) -> None:
    d = sub.add_parser("diagram", help="render the closed-loop diagram (SVG, PNG)")
    d.add_argument("--out", default="diagrams", metavar="DIR")
    d.add_argument("--scenario", default="A")
    d.add_argument("--method", default="aimpc", type=method_arg, help=METHOD_HELP)
    d.set_defaults(func=cmd_diagram)
