"""
Figures of one run, in the layout of the paper's chapter 2 figures.

Matplotlib's object API with the Agg canvas is used directly (no ``pyplot``), so importing
this module never changes the global backend and works without a display.
"""

from pathlib import Path
from typing import Union

from alqg_ros.core.model import PARAM_NAMES
from alqg_ros.core.run_record import RunRecord
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
import numpy as np


#: Figure size in inches and resolution: small PNGs (tens of kB) fit in docs/.
FIGSIZE = (8.0, 5.0)
DPI = 90

_RATE_LABELS = ('omega_r [rad/s]', 'omega_l [rad/s]')
_TORQUE_LABELS = ('tau_r [N m]', 'tau_l [N m]')
_STATE_ERROR_LABELS = ('omega_r error [rad/s]', 'omega_l error [rad/s]',
                       'tau_r error [N m]', 'tau_l error [N m]')


def _title(record: RunRecord, what: str) -> str:
    name = record.meta.get('scenario', '')
    return f'{what}: {name}' if name else what


def _save(figure: Figure, path: Union[str, Path]) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(figure)
    figure.savefig(path, dpi=DPI)
    return path


def plot_state(record: RunRecord, path: Union[str, Path]) -> Path:
    """
    Plot wheel rates with their set-points and the motor torques (paper figs 2.1, 2.3, ...).

    Parameters
    ----------
    record : RunRecord
        The run.
    path : str or pathlib.Path
        PNG file to write.

    Returns
    -------
    pathlib.Path
        The written file.

    """
    figure = Figure(figsize=FIGSIZE, layout='constrained')
    axes = figure.subplots(2, 2, sharex=True)
    for wheel in range(2):
        ax = axes[0, wheel]
        ax.plot(record.t, record.r[:, wheel], 'k--', lw=1.0, label='reference')
        ax.plot(record.t, record.x_true[:, wheel], lw=1.2, label='true')
        ax.plot(record.t, record.x_hat[:, wheel], lw=0.8, alpha=0.7, label='estimate')
        ax.set_ylabel(_RATE_LABELS[wheel])
        ax = axes[1, wheel]
        ax.plot(record.t, record.x_true[:, 2 + wheel], lw=1.2, label='true')
        ax.plot(record.t, record.x_hat[:, 2 + wheel], lw=0.8, alpha=0.7, label='estimate')
        ax.set_ylabel(_TORQUE_LABELS[wheel])
        ax.set_xlabel('t [s]')
    axes[0, 0].legend(loc='best', fontsize='small')
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    figure.suptitle(_title(record, 'System state with wheel-rate reference'))
    return _save(figure, path)


def plot_estimation_error(record: RunRecord, path: Union[str, Path]) -> Path:
    """
    Plot the state estimation error ``x_hat - x_true`` (paper figs 2.2, 2.4, ...).

    Parameters
    ----------
    record : RunRecord
        The run.
    path : str or pathlib.Path
        PNG file to write.

    Returns
    -------
    pathlib.Path
        The written file.

    """
    figure = Figure(figsize=FIGSIZE, layout='constrained')
    axes = figure.subplots(2, 2, sharex=True)
    error = record.x_hat - record.x_true
    for i, ax in enumerate(axes.flat):
        ax.plot(record.t, error[:, i], lw=1.0)
        ax.axhline(0.0, color='k', lw=0.5)
        ax.set_ylabel(_STATE_ERROR_LABELS[i])
        ax.grid(True, alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel('t [s]')
    figure.suptitle(_title(record, 'State estimation error x_hat - x'))
    return _save(figure, path)


def plot_parameters(record: RunRecord, path: Union[str, Path]) -> Path:
    """
    Plot the parameter estimates against the true parameters.

    Parameters
    ----------
    record : RunRecord
        The run.
    path : str or pathlib.Path
        PNG file to write.

    Returns
    -------
    pathlib.Path
        The written file.

    """
    figure = Figure(figsize=FIGSIZE, layout='constrained')
    axes = np.atleast_1d(figure.subplots(3, 1, sharex=True))
    units = ('[N m s/rad]', '[rad/s]', '[rad/s]')
    for i, ax in enumerate(axes):
        ax.plot(record.t, record.theta_true[:, i], 'k--', lw=1.0, label='true')
        ax.plot(record.t, record.theta_hat[:, i], lw=1.2, label='estimate')
        ax.set_ylabel(f'{PARAM_NAMES[i]} {units[i]}')
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc='best', fontsize='small')
    axes[-1].set_xlabel('t [s]')
    figure.suptitle(_title(record, 'Parameter estimates'))
    return _save(figure, path)
