"""The forced van der Pol loop as a gymnasium environment.  Importing this package
registers it: `gymnasium.make('vdp_gym:vdp/ForcedVanDerPol-v0')` imports and makes it in
one call (gymnasium 1.x has no plugin entry points)."""

import gymnasium

from .env import ENV_ID, OBSERVATION, Episode, ForcedVanDerPolEnv, Randomization, observation

if ENV_ID not in gymnasium.registry:
    gymnasium.register(ENV_ID, entry_point='vdp_gym.env:ForcedVanDerPolEnv',
                       disable_env_checker=True)  # held to check_env by the tests instead

__all__ = ['ENV_ID', 'OBSERVATION', 'Episode', 'ForcedVanDerPolEnv', 'Randomization',
           'observation']
