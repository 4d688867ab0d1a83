"""
Where the outputs of a set of runs go (one layout for offline runs, ROS runs and bag reports).

::

    <out>/metrics.json            every scenario's metrics (NaN written as null)
    <out>/metrics.md              the same as a Markdown table, definitions beneath
    <out>/<scenario>/series.csv   one row per step: k, t and every series of the RunRecord
    <out>/<scenario>/series.npz   the same arrays, exact, plus meta as JSON
    <out>/<scenario>/meta.json    the record's meta (scenario, resolved configuration, flags)
    <out>/<scenario>/state.png    wheel rates and torques with the set-points (paper figs 2.1..)
    <out>/<scenario>/estimation_error.png   x_hat - x_true (paper figs 2.2, 2.4, ...)
    <out>/<scenario>/parameters.png         estimates against the truth
"""

from pathlib import Path
import re
from typing import Union

from alqg_ros.core.errors import ScenarioError


METRICS_JSON = 'metrics.json'
METRICS_MD = 'metrics.md'
SERIES_CSV = 'series.csv'
SERIES_NPZ = 'series.npz'
META_JSON = 'meta.json'
STATE_PNG = 'state.png'
ESTIMATION_PNG = 'estimation_error.png'
PARAMETERS_PNG = 'parameters.png'
#: Every per-scenario file, figures last.
SCENARIO_FILES = (SERIES_CSV, SERIES_NPZ, META_JSON, STATE_PNG, ESTIMATION_PNG, PARAMETERS_PNG)

_SAFE_NAME = re.compile(r'^[A-Za-z0-9_.-]+$')


def scenario_dir(out_dir: Union[str, Path], name: str) -> Path:
    """
    Return the directory of one scenario's outputs.

    Parameters
    ----------
    out_dir : str or pathlib.Path
        Output root.
    name : str
        Scenario name: letters, digits, ``_``, ``-`` and ``.`` only, not ``.`` or ``..``.

    Returns
    -------
    pathlib.Path
        ``out_dir / name`` (not created).

    Raises
    ------
    ScenarioError
        If ``name`` could escape ``out_dir`` or is not a plain file name.

    """
    if not isinstance(name, str) or not _SAFE_NAME.match(name) or name in ('.', '..'):
        raise ScenarioError(f'scenario name must be letters, digits, "_", "-" or "." only, '
                            f'got {name!r}')
    return Path(out_dir) / name
