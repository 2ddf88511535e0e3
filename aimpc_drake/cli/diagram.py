"""``aimpc diagram``: render the closed-loop diagram to SVG and PNG, with system Graphviz where it
is installed and pip's ``graphviz-pure`` where not (:mod:`aimpc_drake.viz.render`)."""

from __future__ import annotations

import sys

from ..methods import METHODS
from ..params import load_scenario
from ..viz.render import RENDERERS, write_diagrams
from ._common import METHOD_HELP, method_arg, prepare_out_dir


def _method_or_all(text: str) -> str:
    return text if text == "all" else method_arg(text)


def cmd_diagram(args) -> int:
    sc = load_scenario(args.scenario)
    out = prepare_out_dir(args.out)
    methods = METHODS if args.method == "all" else (args.method,)
    renderer, written = write_diagrams(sc, methods, out, args.renderer)
    print("\n".join(str(p) for p in written))
    print(f"rendered with {renderer}", file=sys.stderr)
    return 0


def add_parser(sub) -> None:
    d = sub.add_parser("diagram", help="render the closed-loop diagram (SVG, PNG): the full "
                       "diagram and the loop only")
    d.add_argument("--out", default="diagrams", metavar="DIR")
    d.add_argument("--scenario", default="A")
    d.add_argument("--method", default="aimpc", type=_method_or_all,
                   help=f"{METHOD_HELP}; or all: {', '.join(METHODS)} (`--method all` "
                        f"regenerates the committed diagrams/)")
    d.add_argument("--renderer", default="auto", choices=RENDERERS,
                   help="auto: Graphviz 'dot' if on the PATH, else graphviz-pure (installed "
                        "with aimpc-drake)")
    d.set_defaults(func=cmd_diagram)
