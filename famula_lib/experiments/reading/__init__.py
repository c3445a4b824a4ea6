"""The reading room of the experiments: how records are read: a run's score and the comparisons, the claims and their
verdicts, the learnability rule, Table I's tables, plain-prose findings, figures (knows no run, only records handed to
it).

It imports only the rooms below it (registry, runs) and learner/, world/, checks. Importing the room imports nothing:
this file holds only its docstring.

Modules:

* :mod:`famula_lib.experiments.reading.statistics`: the readings (train / greedy) and the comparisons (bootstrap, P(A >
  B))
* :mod:`famula_lib.experiments.reading.verdicts`: the verdict rules of the claims, and their text
* :mod:`famula_lib.experiments.reading.claims`: the claims of Section V and their evidence rows (C2 and C3 from notebook
  03's numbers too)
* :mod:`famula_lib.experiments.reading.learnability_rule`: the rule that chooses the world from the map's points
* :mod:`famula_lib.experiments.reading.tables`: Table I from the per-run records, and the markdown tables
* :mod:`famula_lib.experiments.reading.relative`: the verdicts that read an effect relative to the world's level
* :mod:`famula_lib.experiments.reading.findings`: 'What we found': a section's records and claims as plain sentences
* :mod:`famula_lib.experiments.reading.world_figures`: figures of the world: the scene, the clock's properties,
  calibration, rollouts
* :mod:`famula_lib.experiments.reading.plots`: figures of the records: learning curves, Figure 4, where the fingertip
  went; where a figure goes
"""
