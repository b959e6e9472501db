"""Readers of input files into plain data: the TOML aircraft definition
(`jaxwing.io.aircraft`). They sit above `jaxwing.loads` (whose case names they check)
and below `jaxwing.design`, which builds the models from what they read."""
