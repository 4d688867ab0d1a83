"""
Effects a real robot has that do not depend on the plant kind: pure numpy wrappers.

:class:`EffectPlant` wraps any :class:`~alqg_ros.core.plant_interface.PlantInterface` (the model
plant or the MuJoCo plant) and adds, each off by default (the paper has none of them):

- **encoder quantisation** (``encoder_counts`` per wheel revolution): the measured wheel rate is
  the difference of two successive integer counts ``floor(phi / (2 pi / N))`` over ``dt``, as
  an incremental encoder read at every control period gives it (ros2_control hardware
  interfaces of encoder wheels do this). The rate is then quantised to ``2 pi / (N dt)``; at
  1 ms and 1024 counts that is 6.1 rad/s per count, so a real wheel-rate loop at 1 kHz needs a
  fine encoder (or a lower rate). Torques are measured unquantised.
- **measurement delay** (``delay_steps``): ``y_k`` is the measurement taken ``delay_steps``
  periods earlier (bus and driver latency in whole periods); before that the first sample.
- **torque limit** (``torque_limit`` N m): a current-limited motor driver. The driver limits
  the voltage of the period so that the motor torque at its end stays within the limit (the
  first-order motor of eq. 1.8 with the true ``k_bw``, integrated exactly). The controller is
  not told; the applied command and the number of limited steps are recorded.

Sources and the defaults chosen: docs/physics.md.
"""

from collections import deque
from dataclasses import dataclass
import math
from typing import Any, Deque, Dict

from alqg_ros.core.errors import InputTypeError, ParameterError
from alqg_ros.core.model import N_INPUTS
from alqg_ros.core.plant_interface import PlantInterface
from alqg_ros.core.validation import ArrayLike, as_array
import numpy as np


@dataclass(frozen=True)
class EffectsConfig:
    """
    Kind-independent effects of a plant; zero switches each off.

    Attributes
    ----------
    encoder_counts : int
        Encoder counts per wheel revolution, >= 0 (0: rates measured exactly).
    delay_steps : int
        Measurement delay in whole control periods, >= 0.
    torque_limit : float
        Motor torque limit in N m, >= 0 (0: none).

    """

    encoder_counts: int = 0
    delay_steps: int = 0
    torque_limit: float = 0.0

    def __post_init__(self) -> None:
        """Check the ranges."""
        for name in ('encoder_counts', 'delay_steps'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
                raise ParameterError(f'{name} must be an integer >= 0, got {value!r}')
            object.__setattr__(self, name, int(value))
        limit = self.torque_limit
        if isinstance(limit, bool) or not isinstance(limit, (int, float, np.floating)):
            raise InputTypeError(f'torque_limit must be a number, got {type(limit).__name__}')
        if not math.isfinite(float(limit)) or limit < 0.0:
            raise ParameterError(f'torque_limit must be a finite number >= 0, got {limit!r}')
        object.__setattr__(self, 'torque_limit', float(limit))

    @property
    def active(self) -> bool:
        """Return True if any effect is on."""
        return bool(self.encoder_counts or self.delay_steps or self.torque_limit)


def torque_limited_command(u: np.ndarray, tau: np.ndarray, k_bw: np.ndarray, k_g: float,
                           dt: float, limit: float) -> np.ndarray:
    """
    Clip the voltages so that the motor torques end the period inside ``[-limit, limit]``.

    The motor of eq. 1.8 (eq. 1.9's sign) over one period with ``u`` held:
    ``tau_k+1 = e^(-k_bw dt) tau_k + (1 - e^(-k_bw dt)) / k_bw * k_g u``.

    Parameters
    ----------
    u : numpy.ndarray, shape (2,)
        Commanded voltages.
    tau : numpy.ndarray, shape (2,)
        Motor torques at ``t_k``.
    k_bw : numpy.ndarray, shape (2,)
        True motor bandwidths, >= 0.
    k_g : float
        Motor gain.
    dt : float
        Period.
    limit : float
        Torque limit, > 0.

    Returns
    -------
    numpy.ndarray, shape (2,)
        The voltages the driver applies.

    """
    decay = np.exp(-k_bw * dt)
    gain = np.where(k_bw * dt > 1e-12, (1.0 - decay) / np.maximum(k_bw, 1e-300), dt) * k_g
    low = (-limit - decay * tau) / gain
    high = (limit - decay * tau) / gain
    return np.minimum(np.maximum(u, low), high)


class EffectPlant:
    """
    A plant with encoder quantisation, measurement delay and a torque limit.

    Parameters
    ----------
    plant : PlantInterface
        The wrapped plant (any kind).
    effects : EffectsConfig
        The effects.

    """

    def __init__(self, plant: PlantInterface, effects: EffectsConfig) -> None:
        """Wrap ``plant`` at its current step."""
        if not isinstance(effects, EffectsConfig):
            raise InputTypeError(
                f'effects must be an EffectsConfig, got {type(effects).__name__}')
        self._plant = plant
        self._effects = effects
        self._count_size = (2.0 * math.pi / effects.encoder_counts
                            if effects.encoder_counts else 0.0)
        self._counts = self._read_counts()
        self._delayed: Deque[np.ndarray] = deque(maxlen=effects.delay_steps + 1)
        self._y = None
        self.torque_limited_steps = 0
        self.applied_command = np.zeros(N_INPUTS)

    def __getattr__(self, name: str) -> Any:
        """Read everything else (``config``, ``k``, ``t``, ``true_state``...) from the plant."""
        return getattr(self._plant, name)

    @property
    def inner(self) -> PlantInterface:
        """Return the wrapped plant."""
        return self._plant

    def _read_counts(self) -> np.ndarray:
        if not self._count_size:
            return np.zeros(2)
        return np.floor(self._plant.wheel_angles() / self._count_size)

    def measure(self) -> np.ndarray:
        """
        Return the measurement with quantised rates, ``delay_steps`` periods old.

        Returns
        -------
        numpy.ndarray, shape (4,)
            ``y_k`` (the same for repeated calls within a step).

        """
        if self._y is None:
            y = self._plant.measure()
            if self._count_size:
                if self._plant.k == 0:
                    # No earlier count: the first rate is the wrapped plant's, quantised.
                    step = self._count_size / self._plant.config.dt
                    y[:2] = np.round(y[:2] / step) * step
                else:
                    y[:2] = self._rates
            self._delayed.append(y)
            self._y = self._delayed[0]
        return self._y.copy()

    def step(self, u: ArrayLike) -> np.ndarray:
        """
        Apply the torque-limited command over one period and read the encoders.

        Parameters
        ----------
        u : array_like, shape (2,)
            Commanded voltages.

        Returns
        -------
        numpy.ndarray, shape (4,)
            The new true state.

        """
        u = as_array(u, 'u', (N_INPUTS,))
        if self._y is None:
            self.measure()  # the delay line needs every step's sample
        limit = self._effects.torque_limit
        if limit:
            plant = self._plant
            applied = torque_limited_command(
                u, plant.true_state[2:], plant.true_params()[1:], plant.config.constants.k_g,
                plant.config.dt, limit)
            self.torque_limited_steps += int(np.any(applied != u))
            u = applied
        self.applied_command = u
        x = self._plant.step(u)
        if self._count_size:
            counts = self._read_counts()
            self._rates = (counts - self._counts) * self._count_size / self._plant.config.dt
            self._counts = counts
        self._y = None
        return x

    def counters(self) -> Dict[str, int]:
        """Return the wrapped plant's counters and ``torque_limited_steps``."""
        out = dict(self._plant.counters())
        out['torque_limited_steps'] = self.torque_limited_steps
        return out
