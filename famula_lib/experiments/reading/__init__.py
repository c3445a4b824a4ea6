"""The reading room of the experiments: how records are read: a run's score and the comparisons, the claims and their
verdicts, Table I's tables, plain-prose findings, figures (knows no run, only records handed to it).

It imports only the rooms below it (registry, runs) and learner/, world/, checks. Importing the room imports nothing:
this file holds only its docstring.

Modules:

* :mod:`famula_lib.experiments.reading.statistics`: the readings (train / greedy) and the comparisons (bootstrap, P(A >
  B))
* :mod:`famula_lib.experiments.reading.claims`: the claims of Section V, their verdict rules and evidence rows
* :mod:`famula_lib.experiments.reading.tables`: Table I from the per-run records, and the markdown tables
* :mod:`famula_lib.experiments.reading.relative`: the verdicts that read an effect relative to the world's level
* :mod:`famula_lib.experiments.reading.findings`: 'What we found': a section's records and claims as plain sentences
* :mod:`famula_lib.experiments.reading.plots`: figures: the scene, the clock's properties, calibration, rollouts, curves
"""
