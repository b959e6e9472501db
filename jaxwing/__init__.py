"""jaxwing: a differentiable JAX static-aeroelastic solver for wing and wingbox design.

Data flow (one sub-package per step; no module imports a later step, see
tests/test_layering.py):

    geometry  ->  structures, aerodynamics  ->  coupling  ->  loads  ->  io (the file
    reader)  ->  design  ->  optimisation  ->  the CLI and plots

All physics are pure functions of arrays and `equinox.Module` pytrees, in SI units.
Importing jaxwing enables float64 in JAX: Newton solves and finite-difference checks
need it (float32 Newton stalls near 1e-6 relative residual).

`jaxwing.design_jit` is `equinox.filter_jit` with the XLA options jaxwing compiles its
own design programs with: use it for study functions built on the coupled solver at
design mesh sizes (it halves their compile time on a CPU; `design_jit(f,
small_dots=True)` also leaves out XLA's YNNPACK fusions, faster where every dot is
small, as in the sizing step; see `jaxwing._compile`).

Importing jaxwing also sets `OPENBLAS_THREAD_TIMEOUT=4` in the environment unless it is
set: see the comment below.
"""

import os

# JAX's CPU LAPACK kernels (the VLM's LUs) call scipy's OpenBLAS, whose worker threads
# spin for 2^28 cycles (~0.1 s) after each call before they sleep. On a two-core machine
# they take the cores from whatever XLA runs next: an LU of 1000^2 followed by the native
# lattice vjp kernel took 45 ms against 14 + 15 ms apart, and the A320 aeroelastic
# solve and gradient (40 elements, 1000 panels) ran 1.3x slower. With 2^4 cycles they
# sleep at once. OpenBLAS reads the variable when it loads, at JAX's first LAPACK call
# (or a `scipy.linalg` import), so it only takes effect when jaxwing is imported first.
os.environ.setdefault("OPENBLAS_THREAD_TIMEOUT", "4")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

from jaxwing._compile import design_jit  # noqa: E402  (jit for studies built on the solvers)

__version__ = "0.1.0"
