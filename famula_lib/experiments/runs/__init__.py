"""The runs room of the experiments: training and recording: resumable runs, their records on disk, provenance, groups
and sweeps.

It imports only the rooms below it (registry) and learner/, world/, checks. Importing the room imports nothing: this
file holds only its docstring.

Modules:

* :mod:`famula_lib.experiments.runs.provenance`: the behaviour fingerprint, and the check of every record against it
* :mod:`famula_lib.experiments.runs.records`: resumable training of one setting; its per-run, per-episode records on
  disk
* :mod:`famula_lib.experiments.runs.groups`: several tasks sharing a learner config, trained as one lock-step batch
* :mod:`famula_lib.experiments.runs.sweep_tasks`: a sweep's tasks (chunks of runs) and how their records merge
* :mod:`famula_lib.experiments.runs.sweep`: the backends that run a sweep's tasks (process pool, Dask, SLURM)
"""
