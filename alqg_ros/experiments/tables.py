"""Metrics tables: Markdown for docs and reports, the same text for the terminal."""

import math
from typing import Mapping, Optional, Sequence

from alqg_ros.core.metrics import METRIC_DEFINITIONS, MetricDefinition


def format_value(value: Optional[float], digits: int = 4) -> str:
    """
    Format one metric value for a table.

    Parameters
    ----------
    value : float or None
        The value; None and NaN print as ``n/a``.
    digits : int
        Significant digits.

    Returns
    -------
    str
        The text.

    """
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return 'n/a'
    return f'{value:.{digits}g}'


def metrics_table(metrics: Mapping[str, Mapping[str, float]],
                  names: Optional[Sequence[str]] = None,
                  definitions: Mapping[str, MetricDefinition] = METRIC_DEFINITIONS,
                  with_definitions: bool = True) -> str:
    """
    Return a Markdown table: one row per metric, one column per scenario.

    Parameters
    ----------
    metrics : mapping
        Scenario name -> metric name -> value.
    names : sequence of str, optional
        Metrics to show, in order (default: every metric of ``definitions`` present).
    definitions : mapping
        Metric name -> definition (for the units column and the list beneath).
    with_definitions : bool
        Append the list of definitions under the table.

    Returns
    -------
    str
        Markdown text ending in a newline.

    """
    scenarios = list(metrics)
    if names is None:
        present = set()
        for values in metrics.values():
            present.update(values)
        names = [name for name in definitions if name in present]
        names += sorted(present - set(definitions))
    lines = ['| metric | units | ' + ' | '.join(scenarios) + ' |',
             '| --- | --- | ' + ' | '.join('---:' for _ in scenarios) + ' |']
    for name in names:
        units = definitions[name].units if name in definitions else ''
        cells = [format_value(metrics[s].get(name)) for s in scenarios]
        lines.append(f'| {name} | {units} | ' + ' | '.join(cells) + ' |')
    text = '\n'.join(lines) + '\n'
    if with_definitions:
        text += '\nDefinitions:\n\n'
        for name in names:
            if name in definitions:
                item = definitions[name]
                text += f'- `{name}` ({item.units}): {item.definition}.\n'
    return text
