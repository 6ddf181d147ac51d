"""
The middleware settings every process of sdbm_ros starts with (nodes, launcher, tools).

One thing for now: the package's Fast DDS profile, applied only when the user has not chosen a
profile file of their own (``FASTDDS_DEFAULT_PROFILES_FILE``) and the middleware is Fast DDS (the
default; ``RMW_IMPLEMENTATION`` unset or ``rmw_fastrtps_*``):

* ``config/fastdds.xml``: no type propagation (why is in the file);
* ``config/fastdds_localhost.xml`` when discovery stays on this machine
  (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and no ``ROS_STATIC_PEERS``): the same and the
  user data over UDP on loopback instead of shared memory, so that a peer killed at the wrong
  moment cannot stall the survivors' publishing for a second (why is in the file, issue #21).

It must run before the first ``rclpy.init`` of the process, and ``environ`` is what a child
process inherits too; a profile of the package's own that a parent chose is chosen again for
the child's settings (a child started with static peers gets ``fastdds.xml``).
"""

from __future__ import annotations

import os
from typing import MutableMapping

PROFILE_VAR = 'FASTDDS_DEFAULT_PROFILES_FILE'
#: the package's profiles: any discovery range; discovery on this machine only
PROFILES = ('fastdds.xml', 'fastdds_localhost.xml')


def package_profile_name(environ: MutableMapping[str, str]) -> str:
    """Return the file of ``config/`` the settings in ``environ`` call for (of ``PROFILES``)."""
    local = environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') == 'LOCALHOST'
    peers = environ.get('ROS_STATIC_PEERS', '').strip()
    return PROFILES[1] if local and not peers else PROFILES[0]


def use_package_dds_profile(environ: MutableMapping[str, str] | None = None) -> str | None:
    """Point ``FASTDDS_DEFAULT_PROFILES_FILE`` at the package's profile; return the path set."""
    env = os.environ if environ is None else environ
    from ..core.config import config_path
    from ..core.errors import ConfigError

    chosen = env.get(PROFILE_VAR)
    if chosen:
        try:
            ours = {str(config_path(n)) for n in PROFILES}
        except ConfigError:
            ours = set()
        if chosen not in ours:
            return None  # the user's own profile wins
    if not env.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp').startswith('rmw_fastrtps'):
        return None
    try:
        path = str(config_path(package_profile_name(env)))
    except ConfigError:
        return None  # an install without it runs with Fast DDS's own defaults
    env[PROFILE_VAR] = path
    return path
