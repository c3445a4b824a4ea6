"""famula: a literate reproduction of 'A Deep Reinforcement Learning Based Model Supporting Object Familiarization'.

Importing the package registers the Gymnasium environments ``famula/ClockTable-v0`` (:data:`ENV_ID`) and
``famula/SetTheClock-v0`` (:data:`SET_THE_CLOCK_ID`) by *string* entry points, so the package imports none of its own
modules: every layer runs this file (any ``import famula_lib.<layer>...`` does) and none of them reaches another
through it. ``gymnasium.make(ENV_ID)`` imports :mod:`famula_lib.world.env` when it builds the environment
(``SET_THE_CLOCK_ID``: :mod:`famula_lib.world.set_the_clock`).
"""

import time

IMPORTED_AT = time.time()
"""When this process imported the package (s since the epoch): a source file changed after it may differ from the code
the process runs (:mod:`famula_lib.experiments.runs.provenance` keeps nothing then)."""

from gymnasium.envs.registration import register, registry

__all__ = ["ENV_ID", "SET_THE_CLOCK_ID"]
__version__ = "0.1.0"

ENV_ID = "famula/ClockTable-v0"
"""The Gymnasium id of :class:`famula_lib.world.env.ClockTableEnv`."""

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="famula_lib.world.env:ClockTableEnv", max_episode_steps=None)

SET_THE_CLOCK_ID = "famula/SetTheClock-v0"
"""The Gymnasium id of :class:`famula_lib.world.set_the_clock.SetTheClockEnv` (Section VII's follow-up: set the clock to
a given time)."""

if SET_THE_CLOCK_ID not in registry:
    register(id=SET_THE_CLOCK_ID, entry_point="famula_lib.world.set_the_clock:SetTheClockEnv", max_episode_steps=None)
