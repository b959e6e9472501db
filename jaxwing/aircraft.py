"""The TOML aircraft-definition reader under its earlier name: `jaxwing.aircraft` is
`jaxwing.io.aircraft` itself (the same module object, so its functions, classes and
private helpers are all reachable as before), for scripts that import it so."""

import sys

from jaxwing.io import aircraft as _reader

sys.modules[__name__] = _reader
