"""The command room of the experiments: the command line (python -m famula_lib <command>), above everything it runs.

It imports only the rooms below it (registry, runs, reading, studies, paper) and learner/, world/, checks. Importing the
room imports nothing: this file holds only its docstring.

Modules:

* :mod:`famula_lib.experiments.command.cli`: python -m famula_lib list / train / sweep / plan
* :mod:`famula_lib.experiments.command.modules`: the module commands as its subcommands (provenance, search, ...)
* :mod:`famula_lib.experiments.command.migrate_specs`: every record's ``meta.json`` given its whole run spec
"""
