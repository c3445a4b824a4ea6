"""The beyond room of the experiments: what the paper proposes as its next step and does not do, built on what the
studies trained: setting the clock to a given time from the familiarised networks (issue "set the clock").

It imports only the rooms below it (registry, runs, reading, studies) and learner/, world/, checks. Importing the
room imports nothing: this file holds only its docstring.

Modules:

* :mod:`famula_lib.experiments.beyond.familiarised`: Table I's networks retrained bit for bit, kept, widened for a
  new task
* :mod:`famula_lib.experiments.beyond.transfer`: the transfer experiment: its pre-registered protocol and rule, its
  runs and its readings
* :mod:`famula_lib.experiments.beyond.clock_play`: the task's references measured, and a trained network watched as
  it sets the clock
"""
