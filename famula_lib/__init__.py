"""famula: a literate reproduction of 'A Deep Reinforcement Learning Based Model Supporting Object Familiarization'.

Importing the package registers the Gymnasium environment ``famula/ClockTable-v0``.
"""

from gymnasium.envs.registration import register, registry

from famula_lib.world.env import ENV_ID, ClockTableEnv, episode_score

__all__ = ["ENV_ID", "ClockTableEnv", "episode_score"]
__version__ = "0.1.0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="famula_lib.world.env:ClockTableEnv", max_episode_steps=None)
