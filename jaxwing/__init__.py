"""jaxwing: a differentiable JAX static-aeroelastic solver for wing and wingbox design.

Data flow (one sub-package per step):

    geometry  ->  structures, aerodynamics  ->  coupling  ->  loads  ->  design

All physics are pure functions of arrays and `equinox.Module` pytrees, in SI units.
Importing jaxwing enables float64 in JAX: Newton solves and finite-difference checks
need it (float32 Newton stalls near 1e-6 relative residual).

`jaxwing.design_jit` is `equinox.filter_jit` with the XLA options jaxwing compiles its
own design programs with: use it for study functions built on the coupled solver at
design mesh sizes (it halves their compile time on a CPU; `design_jit(f,
small_dots=True)` also leaves out XLA's YNNPACK fusions, faster where every dot is
small, as in the sizing step; see `jaxwing._compile`).
"""

import jax

jax.config.update("jax_enable_x64", True)

from jaxwing._compile import design_jit  # noqa: E402  (jit for studies built on the solvers)

__version__ = "0.1.0"
