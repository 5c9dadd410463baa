"""SUMO simulation: network building, demand, recording scenes, and the gymnasium environment.

libsumo is imported lazily, at the call sites that need it. Importing this package registers
``tasnsc/PedestrianCrossing-v0`` with gymnasium (see :func:`register_envs`).
"""

ENV_ID = "tasnsc/PedestrianCrossing-v0"


def register_envs() -> None:
    """Register ``tasnsc/PedestrianCrossing-v0`` (idempotent); the environment module loads on make()."""
    import gymnasium as gym

    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="sim.gym_env:PedestrianCrossingEnv")


register_envs()
