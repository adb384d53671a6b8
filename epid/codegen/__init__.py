"""C export of the controller (for the target) and of the plant (for checking on the host).

- :mod:`epid.codegen.export` decides every number and name and fills the templates in
  ``templates/`` (real ``.c``/``.h``/``Makefile``/``.ld``/``.s`` files, filled by
  :class:`string.Template`, with no logic in them).
- :mod:`epid.codegen.check` compiles and runs the generated C against the Python
  reference (back-to-back, SIL, PIL, strictness, faults) and returns a verdict.

The C controller mirrors :class:`epid.laws.paper.law.IPDController` operation by operation in
float32; the C plant mirrors :class:`epid.sim.plant.Drive` in double.
"""
