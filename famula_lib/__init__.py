"""famula: a literate reproduction of 'A Deep Reinforcement Learning Based Model Supporting Object Familiarization'.

Importing the package registers the Gymnasium environment ``famula/ClockTable-v0`` (:data:`ENV_ID`) by a *string*
entry point, so the package imports none of its own modules: every layer runs this file (any ``import
famula_lib.<layer>...`` does) and none of them reaches another through it. ``gymnasium.make(ENV_ID)`` imports
:mod:`famula_lib.world.env` when it builds the environment.
"""

import time

IMPORTED_AT = time.time()
"""When this process imported the package (s since the epoch): a source file changed after it may differ from the code
the process runs (:mod:`famula_lib.experiments.runs.provenance` keeps nothing then)."""

from gymnasium.envs.registration import register, registry

__all__ = ["ENV_ID"]
__version__ = "0.1.0"

ENV_ID = "famula/ClockTable-v0"
"""The Gymnasium id of :class:`famula_lib.world.env.ClockTableEnv`."""

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="famula_lib.world.env:ClockTableEnv", max_episode_steps=None)
