"""
Make the ament index find a venv install when nothing has set ``AMENT_PREFIX_PATH``.

``pip install .`` puts the ament index marker, package.xml, config/ and every message
package's ``share/<pkg>/msg`` under ``sys.prefix``, but nothing exports ``AMENT_PREFIX_PATH``
there (a ROS workspace's ``setup.bash`` does that). The entry points call
:func:`ensure_ament_prefix` so ``.venv/bin/alqg`` works without sourcing anything; a value set
by the user or a workspace is never changed.
"""

import os
import sys
from typing import MutableMapping, Optional


def ensure_ament_prefix(prefix: Optional[str] = None,
                        environ: Optional[MutableMapping[str, str]] = None) -> bool:
    """
    Export ``AMENT_PREFIX_PATH=prefix`` if it is unset and ``prefix`` holds this package's index.

    Parameters
    ----------
    prefix : str, optional
        Install prefix to offer (default: ``sys.prefix``, the running venv).
    environ : mapping, optional
        Environment to change (default: ``os.environ``, inherited by child processes).

    Returns
    -------
    bool
        True if the variable was set here.

    """
    environ = os.environ if environ is None else environ
    prefix = sys.prefix if prefix is None else prefix
    if environ.get('AMENT_PREFIX_PATH'):
        return False
    marker = os.path.join(prefix, 'share', 'ament_index', 'resource_index', 'packages',
                          'alqg_ros')
    if not os.path.isfile(marker):
        return False
    environ['AMENT_PREFIX_PATH'] = prefix
    return True
