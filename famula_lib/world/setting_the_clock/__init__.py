"""The parts of ``famula/SetTheClock-v0``, one job each: ``face`` (the task's magnitudes, the clock's angles and target
times), ``env`` (the environment), ``controller`` (the scripted upper reference), ``evaluation`` (success and steps
over seeded episodes). :mod:`famula_lib.world.set_the_clock` describes the task and names every public name of them;
this package's ``__init__`` imports nothing."""
