"""Registration of the environments with Gymnasium.

:func:`register_envs` registers ``bioloid/Handstand-v0`` and ``bioloid/Swingup-v0`` (and
their vector entry points), ``bioloid/HumanoidStand-v0`` and ``bioloid/HumanoidWalk-v0``;
importing :mod:`bioloid.envs` calls it, and so does ``import gymnasium`` once the package is
installed (:mod:`bioloid._gymnasium_hook`; Gymnasium 1.0 removed the plugin loader that read
the entry point ``[project.entry-points."gymnasium.envs"] bioloid =
"bioloid.envs.registration:register_envs"``, which the package still declares for 0.26-0.29).
The id written ``"bioloid.envs:bioloid/Handstand-v0"`` works too (docs/envs.md).
"""

from __future__ import annotations

import gymnasium as gym

#: The environment ids and their classes (``module:Class``).
ENVS = {
    "bioloid/Handstand-v0": "bioloid.envs.gymnast:HandstandEnv",
    "bioloid/Swingup-v0": "bioloid.envs.gymnast:SwingupEnv",
    "bioloid/HumanoidStand-v0": "bioloid.envs.humanoid:HumanoidStandEnv",
    "bioloid/HumanoidWalk-v0": "bioloid.envs.humanoid_walk:HumanoidWalkEnv",
}
VECTOR_ENVS = {
    "bioloid/Handstand-v0": "bioloid.envs.vector:HandstandVectorEnv",
    "bioloid/Swingup-v0": "bioloid.envs.vector:SwingupVectorEnv",
}


def register_envs() -> None:
    """Register the environments (again is harmless: an id already there is kept)."""
    for env_id, entry in ENVS.items():
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point=entry,
            vector_entry_point=VECTOR_ENVS.get(env_id),
            disable_env_checker=False,
        )
