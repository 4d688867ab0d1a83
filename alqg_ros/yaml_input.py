"""
Reading the YAML files users hand to this package (scenario files, ROS params files) safely.

Three things go wrong with ``yaml.safe_load(open(path))`` on such a file, each checked here
before anything is built from it, with an error that names the file:

- bytes that are not UTF-8 end in a ``UnicodeDecodeError`` traceback: refused with the
  offset of the first bad byte;
- aliases (``*name``) let a few hundred bytes expand to gigabytes ("billion laughs": a 533-byte
  file took 4 GB as a scenario, 32 s to a MemoryError as a params file). The event stream is
  scanned first (linear in the file's size: an alias is one event, never expanded) and any
  alias is refused: neither a scenario nor a params file needs one;
- a number written ``1e-4`` or ``1.0e9`` is text to PyYAML (YAML 1.1 wants a dot and a signed
  exponent): :func:`yaml_float_spelling` gives the spelling it reads as a number.
"""

import os
import re
from typing import Any, Optional, Union

from alqg_ros.core.errors import ScenarioError
import yaml


PathLike = Union[str, 'os.PathLike[str]']
#: A number PyYAML reads as text: a mantissa and an exponent without a dot or a sign.
_EXPONENT = re.compile(r'^([-+]?)(\d*)(?:\.(\d*))?[eE]([-+]?)(\d+)$')


def read_text(path: PathLike, what: str = 'file') -> str:
    """
    Return the text of a UTF-8 file.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    what : str
        What it is, for error messages (``'scenario file'``, ``'params file'``).

    Returns
    -------
    str
        The decoded text.

    Raises
    ------
    ScenarioError
        If it cannot be read or is not UTF-8; the message names the file.

    """
    try:
        with open(path, 'rb') as stream:
            data = stream.read()
    except OSError as error:
        raise ScenarioError(f'{path}: cannot read {what}: {error}') from error
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError as error:
        raise ScenarioError(
            f'{path}: {what} is not UTF-8 text (byte 0x{data[error.start]:02x} at offset '
            f'{error.start}); save it as UTF-8') from error


def refuse_aliases(text: str, path: PathLike, what: str = 'file') -> None:
    """
    Refuse YAML text that holds an alias, before anything is composed from it.

    Parameters
    ----------
    text : str
        The YAML text.
    path : str or os.PathLike
        Its file, for the message.
    what : str
        What it is, for the message.

    Raises
    ------
    ScenarioError
        At the first alias (with its line), or if the text is not valid YAML.

    """
    try:
        for event in yaml.parse(text, Loader=yaml.SafeLoader):
            if isinstance(event, yaml.AliasEvent):
                line = event.start_mark.line + 1
                raise ScenarioError(
                    f'{path}: line {line}: YAML alias *{event.anchor} refused: a {what} needs '
                    'no aliases, and they let a small file expand without bound (write the '
                    'values out)')
    except yaml.YAMLError as error:
        raise ScenarioError(f'{path}: not valid YAML: {error}') from error


def load_yaml(path: PathLike, what: str = 'file', loader: Optional[type] = None) -> Any:
    """
    Read, check (UTF-8, no aliases) and parse a YAML file with a safe loader.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    what : str
        What it is, for error messages.
    loader : type, optional
        A ``yaml.SafeLoader`` subclass (default ``yaml.SafeLoader``).

    Returns
    -------
    object
        Plain dicts, lists, strings and numbers.

    Raises
    ------
    ScenarioError
        As :func:`read_text` and :func:`refuse_aliases`, or for invalid YAML.

    """
    text = read_text(path, what)
    refuse_aliases(text, path, what)
    try:
        return yaml.load(text, Loader=loader or yaml.SafeLoader)  # noqa: S506 (SafeLoader)
    except yaml.YAMLError as error:
        raise ScenarioError(f'{path}: not valid YAML: {error}') from error


def yaml_float_spelling(text: str) -> Optional[str]:
    """
    Return how to write ``text`` so that PyYAML reads it as a number, if it is one.

    Parameters
    ----------
    text : str
        A value PyYAML read as a string, for example ``'1e-4'`` or ``'1.0e9'``.

    Returns
    -------
    str or None
        ``'1.0e-4'``, ``'1.0e+9'``...: the same number with a dot and a signed exponent
        (checked to load as that float), or None if ``text`` is no such number.

    """
    match = _EXPONENT.match(text.strip())
    if match is None:
        return None
    sign, whole, fraction, exponent_sign, exponent = match.groups()
    if not whole and not fraction:
        return None
    spelling = (f'{sign}{whole or "0"}.{fraction or "0"}e{exponent_sign or "+"}'
                f'{int(exponent)}')
    value = yaml.safe_load(spelling)
    if not isinstance(value, float) or value != float(text):
        return None
    return spelling
