"""Gymnasium ids of prefpipe's own environments, registered lazily (by entry-point string), so
``import prefpipe`` makes ``gymnasium.make("prefpipe/SocialNav-v0")`` work without importing the
env's code; ``gymnasium.make("prefpipe:prefpipe/SocialNav-v0")`` works too."""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

SOCIAL_NAV_ID = "prefpipe/SocialNav-v0"
SOCIAL_NAV_MAX_EPISODE_STEPS = 300
"""30 s at the default dt = 0.1 s."""


def register_envs() -> None:
    """Registers prefpipe's environments with Gymnasium; calling it again does nothing."""
    if SOCIAL_NAV_ID not in registry:
        register(
            id=SOCIAL_NAV_ID,
            entry_point="prefpipe.envs.social_nav:SocialNavEnv",
            max_episode_steps=SOCIAL_NAV_MAX_EPISODE_STEPS,
        )
