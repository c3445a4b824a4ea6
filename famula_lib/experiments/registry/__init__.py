"""The registry room of the experiments: what to train, where, and how much: worlds as data, settings, protocols and
profiles, the learnability map's plan.

It imports only the rooms below it (none) and learner/, world/, checks. Importing the room imports nothing: this file
holds only its docstring.

Modules:

* :mod:`famula_lib.experiments.registry.worlds`: named variants of the clock table's constants, and the env of a world
* :mod:`famula_lib.experiments.registry.settings`: settings, protocols, profiles and variants of Section V
* :mod:`famula_lib.experiments.registry.spec`: :class:`RunSpec`, one run's whole specification, what travels to the
  trainer and into ``meta.json``; variants as its transforms; the learner flags of the command line
* :mod:`famula_lib.experiments.registry.learnability_plan`: the learnability map's plan: its tasks, stage 1 and stage 2
"""
