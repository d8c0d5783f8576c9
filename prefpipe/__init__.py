"""prefpipe: human preferences on top of a baseline reward (Marta et al., ICRA 2023).

Importing the package registers its Gymnasium environments (``prefpipe/SocialNav-v0``).
"""

from prefpipe.registration import register_envs

register_envs()
