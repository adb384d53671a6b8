"""The rig family: seeded plausible drives and the user's chain on each (issue 10).

- :mod:`epid.rigs.family`: the rigs (:func:`~epid.rigs.family.rig`, their truths, the seed
  ranges, the closed-loop moves);
- :mod:`epid.rigs.identify`: the user's identification chain on a rig's simulated logs
  (cached);
- :mod:`epid.rigs.loop`: a law's closed loop on a rig (the exported C, or the Python
  reference);
- :mod:`epid.rigs.evaluate`: every rig, law and load, with the per-move records;
- :mod:`epid.rigs.stats`: the figures over the family.

Used by the tests and ``bench/bench_rigs.py``; the CLI does not import it (the accuracy
check reads :func:`epid.rigs.family.move_plan` and :data:`epid.rigs.loop.HOLD`).
"""
