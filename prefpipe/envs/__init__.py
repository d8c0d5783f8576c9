"""prefpipe's own Gymnasium environments; importing this package registers them.

``prefpipe/SocialNav-v0``: :class:`~prefpipe.envs.social_nav.SocialNavEnv`, the social
navigation task of Marta et al. (ICRA 2023), Sec. V-B.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

SOCIAL_NAV_ID = "prefpipe/SocialNav-v0"
SOCIAL_NAV_MAX_EPISODE_STEPS = 300
"""30 s at the default dt = 0.1 s."""

__all__ = ["SOCIAL_NAV_ID", "SOCIAL_NAV_MAX_EPISODE_STEPS", "register_envs"]


def register_envs() -> None:
    """Registers prefpipe's environments with Gymnasium; calling it again does nothing."""
    if SOCIAL_NAV_ID not in registry:
        register(
            id=SOCIAL_NAV_ID,
            entry_point="prefpipe.envs.social_nav:SocialNavEnv",
            max_episode_steps=SOCIAL_NAV_MAX_EPISODE_STEPS,
        )


register_envs()
