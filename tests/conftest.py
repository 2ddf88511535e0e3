import os

import matplotlib

matplotlib.use("Agg")

# The licence-free backend is what CI must prove; AIMPC_TEST_BACKEND overrides it.
TEST_BACKEND = os.environ.get("AIMPC_TEST_BACKEND", "bnb")
