"""
The registry of plant kinds: ``plant: {kind: ..., options}`` of a scenario -> a plant object.

Core knows one kind, ``model`` (:class:`alqg_ros.core.plant.Plant`, eqs. 1.2-1.11). Other
kinds live in layers above core and register themselves when imported
(:mod:`alqg_ros.plants` registers ``mujoco``), so core never imports a physics engine and the
imports still go one way. Each kind declares its options as a table of :class:`OptionSpec`
(name, default, range, description) from which the scenario reader and the plant node's ROS
parameters are both built. :func:`make_plant` builds the kind a
:class:`~alqg_ros.core.plant.PlantConfig` names and wraps it in the kind-independent effects
(:mod:`alqg_ros.core.plant_effects`) when any is on.
"""

from dataclasses import dataclass
import math
from typing import Any, Callable, Dict, Mapping, Optional, Tuple

from alqg_ros.core.errors import InputTypeError, ParameterError
from alqg_ros.core.plant_interface import PlantInterface


@dataclass(frozen=True)
class OptionSpec:
    """
    One option of a plant kind.

    Attributes
    ----------
    name : str
        Key in the scenario file's ``plant`` section (ROS parameter ``plant.<name>``).
    default : float, int or str
        Default value; its type is the option's type.
    description : str
        What it is, with its unit and its source.
    low, high : float
        Inclusive range of a number (``low`` excluded when ``low_open``).
    low_open : bool
        Whether ``low`` itself is excluded.
    choices : tuple of str, optional
        Allowed values of a string.

    """

    name: str
    default: Any
    description: str
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    choices: Optional[Tuple[str, ...]] = None

    def range_text(self) -> str:
        """
        Describe the allowed values, for error messages.

        Returns
        -------
        str
            For example ``'a number >= 0'`` or ``'one of two, ball'``.

        """
        if self.choices is not None:
            return 'one of ' + ', '.join(self.choices)
        kind = 'an integer' if isinstance(self.default, int) else 'a finite number'
        if self.low == -math.inf and self.high == math.inf:
            return kind
        if self.high == math.inf:
            return f'{kind} {">" if self.low_open else ">="} {self.low:g}'
        return f'{kind} in {"(" if self.low_open else "["}{self.low:g}, {self.high:g}]'

    def check(self, value: Any) -> Any:
        """
        Return ``value`` converted to the option's type, or raise naming the range.

        Parameters
        ----------
        value : object
            Candidate value.

        Returns
        -------
        float, int or str
            The checked value.

        Raises
        ------
        ParameterError
            If the value has the wrong type or is out of range.

        """
        bad = ParameterError(f'{self.name} must be {self.range_text()}, got {value!r}')
        if self.choices is not None:
            if value not in self.choices:
                raise bad
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad
        if isinstance(self.default, int) and not isinstance(self.default, bool):
            if not float(value).is_integer():
                raise bad
            value = int(value)
        else:
            value = float(value)
        if (not math.isfinite(value) or value < self.low or value > self.high
                or (self.low_open and value == self.low)):
            raise bad
        return value


@dataclass(frozen=True)
class PlantKind:
    """
    A registered plant kind.

    Attributes
    ----------
    name : str
        The kind (``plant.kind``).
    factory : callable
        ``factory(config) -> PlantInterface``.
    options : tuple of OptionSpec
        The kind's options.
    description : str
        One line for help texts.

    """

    name: str
    factory: Callable[[Any], PlantInterface]
    options: Tuple[OptionSpec, ...] = ()
    description: str = ''


_KINDS: Dict[str, PlantKind] = {}


def register_plant_kind(kind: PlantKind) -> None:
    """
    Register (or re-register, same name) a plant kind.

    Parameters
    ----------
    kind : PlantKind
        The kind.

    Raises
    ------
    InputTypeError
        If ``kind`` is not a :class:`PlantKind`.

    """
    if not isinstance(kind, PlantKind):
        raise InputTypeError(f'kind must be a PlantKind, got {type(kind).__name__}')
    _KINDS[kind.name] = kind


def plant_kind(name: str) -> PlantKind:
    """
    Return the registered kind ``name``.

    Parameters
    ----------
    name : str
        The kind.

    Returns
    -------
    PlantKind
        The kind.

    Raises
    ------
    ParameterError
        If no such kind is registered (the message lists the registered ones).

    """
    _register_model()
    try:
        return _KINDS[name]
    except (KeyError, TypeError):
        raise ParameterError(
            f'plant kind must be one of {", ".join(plant_kind_names())}, got {name!r} '
            '(kinds outside core register when alqg_ros.plants is imported)') from None


def plant_kind_names() -> Tuple[str, ...]:
    """Return the registered kinds, ``model`` first."""
    _register_model()
    return ('model',) + tuple(sorted(name for name in _KINDS if name != 'model'))


def check_options(name: str, options: Mapping[str, Any]) -> Dict[str, Any]:
    """
    Check the options of kind ``name`` and fill in the defaults.

    Parameters
    ----------
    name : str
        The kind.
    options : mapping
        Option name -> value (missing ones take their default).

    Returns
    -------
    dict
        Every option of the kind, checked, in declaration order.

    Raises
    ------
    ParameterError
        On an unknown option or a value out of its range.

    """
    kind = plant_kind(name)
    if not isinstance(options, Mapping):
        raise InputTypeError(f'plant options must be a mapping, got {type(options).__name__}')
    known = {spec.name: spec for spec in kind.options}
    unknown = sorted(str(key) for key in options if key not in known)
    if unknown:
        raise ParameterError(f'plant kind {name!r} has no option(s) {", ".join(unknown)}; '
                             f'allowed: {", ".join(known) or "none"}')
    return {spec.name: spec.check(options.get(spec.name, spec.default))
            for spec in kind.options}


def make_plant(config: Any) -> PlantInterface:
    """
    Build the plant that ``config.kind`` names, with its effects.

    Parameters
    ----------
    config : alqg_ros.core.plant.PlantConfig
        The plant definition.

    Returns
    -------
    PlantInterface
        The plant (an :class:`~alqg_ros.core.plant_effects.EffectPlant` around it when
        ``config.effects`` switches any effect on).

    """
    from alqg_ros.core.plant_effects import EffectPlant
    plant = plant_kind(config.kind).factory(config)
    if config.effects.active:
        plant = EffectPlant(plant, config.effects)
    return plant


def _register_model() -> None:
    if 'model' not in _KINDS:
        from alqg_ros.core.plant import Plant
        _KINDS['model'] = PlantKind(
            'model', Plant, (), 'the paper model, eqs. 1.2-1.11 (exact or Dormand-Prince)')
