"""aimpc-drake: adaptive interactive mixed-integer MPC for highway merging, on Drake."""

import os

# One BLAS thread unless the user asked for more.  The dense linear algebra here is small
# (condensing, KKT solves: matrices of ~100 x 100), where threaded OpenBLAS only adds
# synchronisation; on a 2-core machine with other work its spinning threads make each MPC
# step's condensing several times slower (a 4 s run of A with gurobipy: 4.8 s against
# 9.2-15.4 s with 2 threads; `aimpc reproduce --backend bnb`: 6.2 s against 9.5 s of loops,
# identical tables).  It takes effect when numpy is first imported after this.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

__version__ = "0.1.0"
