"""Default names of the package's systems: readable and unique within a process.

Drake refuses two systems of one name in a diagram. A system built without a ``name`` gets
its kind's base name the first time (``nv_plant``) and ``base#2``, ``base#3``, ... after, so
several plants, drivers or loggers built with default names live in one builder. The
package's own diagrams name every system explicitly (``nv_plant_1``, ...), so their names and
renderings do not depend on what else the process built.
"""

from __future__ import annotations

import itertools
from collections import defaultdict

_COUNTS: defaultdict[str, itertools.count] = defaultdict(lambda: itertools.count(1))


def default_name(base: str) -> str:
    """``base`` for the first default-named system of this kind, then ``base#2``, ..."""
    n = next(_COUNTS[base])
    return base if n == 1 else f"{base}#{n}"
