"""The arrays of one run, filled the same way offline, from a live ROS graph or from a bag."""

from dataclasses import dataclass, field
from typing import Dict, Optional

from alqg_ros.core.errors import ShapeError
import numpy as np


#: Series of a record and the width of one sample of each.
SERIES_WIDTHS = {
    'x_true': 4,      # true state [omega_r, omega_l, tau_r, tau_l] at t_k
    'y': 4,           # measurement at t_k (x_true plus sensor noise)
    'x_hat': 4,       # observer state at t_k, before it has seen y_k
    'u': 2,           # command applied over [t_k, t_k+1], V
    'r': 2,           # wheel-rate set-point at t_k, rad/s
    'theta_hat': 3,   # estimates [k_f, k_bw_r, k_bw_l] used for u_k
    'theta_true': 3,  # true parameters at t_k
}


@dataclass
class RunRecord:
    """
    Time series of one run: N samples at ``t_k = k dt``, ``k = 0 .. N-1``.

    Attributes
    ----------
    dt : float
        Control period in seconds.
    t : numpy.ndarray, shape (N,)
        Sample times.
    x_true, y, x_hat : numpy.ndarray, shape (N, 4)
        True state, measurement and state estimate.
    u : numpy.ndarray, shape (N, 2)
        Commands in volts.
    r : numpy.ndarray, shape (N, 2)
        Wheel-rate set-points.
    theta_hat, theta_true : numpy.ndarray, shape (N, 3)
        Parameter estimates and truth.
    meta : dict
        Scenario name, adapter, configuration and anything else worth recording.

    """

    dt: float
    t: np.ndarray
    x_true: np.ndarray
    y: np.ndarray
    x_hat: np.ndarray
    u: np.ndarray
    r: np.ndarray
    theta_hat: np.ndarray
    theta_true: np.ndarray
    meta: Dict[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        """Check that every series has N rows of the right width."""
        n = np.shape(self.t)[0] if np.ndim(self.t) == 1 else -1
        if n < 0:
            raise ShapeError(f't must have shape (N,), got {np.shape(self.t)}')
        for name, width in SERIES_WIDTHS.items():
            shape = np.shape(getattr(self, name))
            if shape != (n, width):
                raise ShapeError(f'{name} must have shape ({n}, {width}), got {shape}')

    @property
    def n_steps(self) -> int:
        """Return the number of samples N."""
        return int(self.t.shape[0])


class RunRecordBuilder:
    """
    Collect one sample per step and turn them into a :class:`RunRecord`.

    Parameters
    ----------
    dt : float
        Control period in seconds.
    capacity : int, optional
        Expected number of steps (grows beyond it if needed).

    """

    def __init__(self, dt: float, capacity: int = 1024) -> None:
        self._dt = dt
        self._t = []
        self._series = {name: [] for name in SERIES_WIDTHS}
        self._capacity = capacity

    def append(self, t: float, **samples: np.ndarray) -> None:
        """
        Append one step.

        Parameters
        ----------
        t : float
            Sample time.
        **samples : numpy.ndarray
            One array per name of ``SERIES_WIDTHS``, each of that width.

        Raises
        ------
        ShapeError
            If a series is missing, unknown or of the wrong width.

        """
        if set(samples) != set(SERIES_WIDTHS):
            missing = sorted(set(SERIES_WIDTHS) - set(samples))
            unknown = sorted(set(samples) - set(SERIES_WIDTHS))
            raise ShapeError(f'append needs exactly {sorted(SERIES_WIDTHS)}; '
                             f'missing {missing}, unknown {unknown}')
        for name, value in samples.items():
            value = np.asarray(value, dtype=np.float64)
            if value.shape != (SERIES_WIDTHS[name],):
                raise ShapeError(
                    f'{name} must have shape ({SERIES_WIDTHS[name]},), got {value.shape}')
            self._series[name].append(value.copy())
        self._t.append(float(t))

    def __len__(self) -> int:
        """Return the number of steps appended so far."""
        return len(self._t)

    def build(self, meta: Optional[Dict[str, object]] = None) -> RunRecord:
        """
        Return the collected steps as a :class:`RunRecord`.

        Parameters
        ----------
        meta : dict, optional
            Metadata to attach.

        Returns
        -------
        RunRecord
            The record (arrays are copies).

        """
        arrays = {
            name: (np.vstack(rows) if rows else np.zeros((0, SERIES_WIDTHS[name])))
            for name, rows in self._series.items()
        }
        return RunRecord(dt=self._dt, t=np.asarray(self._t, dtype=np.float64),
                         meta=dict(meta or {}), **arrays)
