"""The runs room of the experiments: training and recording: resumable runs, their records on disk, provenance, groups
and sweeps, trained agents kept, notebook 03's results file, notebook 04's world checks.

It imports only the rooms below it (registry) and learner/, world/, checks. Importing the room imports nothing: this
file holds only its docstring.

Modules:

* :mod:`famula_lib.experiments.runs.provenance`: the behaviour fingerprint, and the check of every record against it
* :mod:`famula_lib.experiments.runs.training_path`: the one way to train any batch of runs resumably (a setting's,
  a chunk's, a group's), its checkpoints, and the stamp of a record's meta
* :mod:`famula_lib.experiments.runs.records`: resumable training of one setting; its per-run, per-episode records on
  disk
* :mod:`famula_lib.experiments.runs.groups`: several tasks sharing a learner config, trained as one lock-step batch
* :mod:`famula_lib.experiments.runs.sweep_tasks`: a sweep's tasks (chunks of runs): planned, and one trained into its
  chunk's records
* :mod:`famula_lib.experiments.runs.sweep_merge`: a setting's finished chunks merged into its ordinary record
* :mod:`famula_lib.experiments.runs.sweep_backends`: the backends that run a sweep's tasks (process pool, Dask, SLURM)
* :mod:`famula_lib.experiments.runs.sweep`: a sweep run: what is done already, the driver's log and progress, merging
* :mod:`famula_lib.experiments.runs.agents`: the best and the median run's trained networks, exported and loaded back
* :mod:`famula_lib.experiments.runs.results_file`: notebook 03's results file, written atomically and read back
* :mod:`famula_lib.experiments.runs.world_checks`: notebook 04's physics checks and reference policies of a world,
  measured, written and read back
"""
