"""prefpipe's own Gymnasium environments (registered on ``import prefpipe``).

``prefpipe/SocialNav-v0``: :class:`~prefpipe.envs.social_nav.SocialNavEnv`, the social
navigation task of Marta et al. (ICRA 2023), Sec. V-B.
"""

from __future__ import annotations

from prefpipe.registration import SOCIAL_NAV_ID, SOCIAL_NAV_MAX_EPISODE_STEPS, register_envs

__all__ = ["SOCIAL_NAV_ID", "SOCIAL_NAV_MAX_EPISODE_STEPS", "register_envs"]
