"""The studies room of the experiments: what each study measures and trains: notebooks 02-03, the learnability map, the
searches, the SB3 baseline, trained agents played, the score's readings, Table I at the paper's scale (and its memory
axis) and in the chosen world.

It imports only the rooms below it (registry, runs, reading) and learner/, world/, checks. Importing the room imports
nothing: this file holds only its docstring.

Modules:

* :mod:`famula_lib.experiments.studies.model_study`: notebook 02's measurements (Section III, the model)
* :mod:`famula_lib.experiments.studies.q_network_study`: notebook 03's measurements (Section IV, the Q-network)
* :mod:`famula_lib.experiments.studies.reference_run`: the readable learner on the clock table of a world
* :mod:`famula_lib.experiments.studies.learnability`: the learnability map run, its records read, the rule applied
* :mod:`famula_lib.experiments.studies.search`: the randomized grid search
* :mod:`famula_lib.experiments.studies.optuna_search`: Optuna over the learner's open choices in a world
* :mod:`famula_lib.experiments.studies.sb3_baseline`: Stable-Baselines3's DQN on the same environment
* :mod:`famula_lib.experiments.studies.trained_agent`: trained networks played: greedily into GIFs, or with learning on
* :mod:`famula_lib.experiments.studies.score_reading`: trained networks played four ways: what the score measures
* :mod:`famula_lib.experiments.studies.paper_scale`: Table I at the paper's scale: the pre-registered protocol, its
  commands and its records
* :mod:`famula_lib.experiments.studies.memory_axis`: the memory axis read: one row per replay capacity, its figure
* :mod:`famula_lib.experiments.studies.learnability` (its choice): the chosen world and its Table I's records (and its
  sensitivity study's), pending settings named
"""
