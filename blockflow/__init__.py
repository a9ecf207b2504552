"""blockflow: a declarative, YAML-configured block-diagram runtime for robot control."""

import os

__version__ = "0.1.0"

# Blocks compute with vectors of a few elements, which BLAS runs on the calling thread; a
# BLAS thread pool would only wait beside the domains' threads on the robot's cores, and
# starting OpenBLAS's pool costs ~0.1 s of CPU in every process on this 2-core machine
# (bench/startup.py). Set before numpy is first imported; a value the user set is kept, and
# a numpy imported before blockflow keeps its pool.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
