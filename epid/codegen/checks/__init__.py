"""The checks of ``epid export-c --check``, one module per check; :mod:`epid.codegen.check`
is their front (:func:`~epid.codegen.check.run_checks` and the names callers import).

==============  ==============================================================
accuracy        :mod:`.accuracy`: the C closed loop on the project's drive
linear loop     :mod:`.linear`: the sampled I-PD loop with the dead time
back-to-back    :mod:`.b2b`: the C against the law's Python reference (and PIL)
SIL             :mod:`.sil`: the C closed loop against the Python closed loop
strict          :mod:`.strict` (compilers), :mod:`.cppcheck`, :mod:`.sanitizers`
faults          :mod:`.faults` (the laws' pieces in :mod:`.scenarios`)
footprint       :mod:`.footprint`: flash and RAM on the Cortex-M4F
real-time       :mod:`.realtime`: the worst step's cycle bound as a share of T
instructions    :mod:`.instructions`: a benchmark's figure, not a ``--check`` one
==============  ==============================================================
"""
