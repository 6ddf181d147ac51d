"""
The middleware settings every process of sdbm_ros starts with (nodes, launcher, tools).

One thing for now: the package's Fast DDS profile (``config/fastdds.xml``: no type
propagation; why is in the file), applied only when the user has not chosen a profile file of
their own (``FASTDDS_DEFAULT_PROFILES_FILE``) and the middleware is Fast DDS (the default;
``RMW_IMPLEMENTATION`` unset or ``rmw_fastrtps_*``).  It must run before the first ``rclpy.init``
of the process, and ``environ`` is what a child process inherits too.
"""

from __future__ import annotations

import os
from typing import MutableMapping

PROFILE_VAR = 'FASTDDS_DEFAULT_PROFILES_FILE'


def use_package_dds_profile(environ: MutableMapping[str, str] | None = None) -> str | None:
    """Point ``FASTDDS_DEFAULT_PROFILES_FILE`` at the package's profile; return the path set."""
    env = os.environ if environ is None else environ
    if env.get(PROFILE_VAR):
        return None  # the user's own profile wins
    if not env.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp').startswith('rmw_fastrtps'):
        return None
    from ..core.config import config_path
    from ..core.errors import ConfigError

    try:
        path = str(config_path('fastdds.xml'))
    except ConfigError:
        return None  # an install without it runs with Fast DDS's own defaults
    env[PROFILE_VAR] = path
    return path
