"""
Write the outputs of a set of runs: series, figures, metrics (layout in :mod:`.paths`).

:func:`write_outputs` is the one entry point the offline ``alqg sim``, the ROS runner and the
bag report all call, so their outputs are directly comparable. It needs only
:class:`~alqg_ros.core.run_record.RunRecord` objects.
"""

import dataclasses
import json
import math
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Union

from alqg_ros.core.errors import InputTypeError
from alqg_ros.core.metrics import compute_metrics, METRIC_DEFINITIONS
from alqg_ros.core.model import PARAM_NAMES, STATE_NAMES
from alqg_ros.core.run_record import RunRecord, SERIES_WIDTHS
from alqg_ros.experiments import paths
from alqg_ros.experiments.tables import metrics_table
import numpy as np


#: Column names of each series in series.csv.
COLUMN_NAMES = {
    'x_true': tuple(f'x_true_{n}' for n in STATE_NAMES),
    'y': tuple(f'y_{n}' for n in STATE_NAMES),
    'x_hat': tuple(f'x_hat_{n}' for n in STATE_NAMES),
    'u': ('u_r', 'u_l'),
    'r': ('r_omega_r', 'r_omega_l'),
    'theta_hat': tuple(f'theta_hat_{n}' for n in PARAM_NAMES),
    'theta_true': tuple(f'theta_true_{n}' for n in PARAM_NAMES),
}


def _jsonable(value: Any) -> Any:
    """Turn arrays, numpy scalars, dataclasses and NaN into JSON-safe values (NaN -> None)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        return _jsonable(value.item())
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (str, int, bool)) or value is None:
        return value
    return repr(value)


def write_json(data: Any, path: Union[str, Path]) -> Path:
    """
    Write ``data`` as indented JSON (NaN and infinities as null).

    Parameters
    ----------
    data : object
        Dicts, lists, numbers, strings, arrays, dataclasses.
    path : str or pathlib.Path
        File to write.

    Returns
    -------
    pathlib.Path
        The written file.

    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_jsonable(data), indent=2, allow_nan=False) + '\n',
                    encoding='utf-8')
    return path


def write_series_csv(record: RunRecord, path: Union[str, Path]) -> Path:
    """
    Write one row per step: ``k, t`` then every series (17 significant digits, exact).

    Parameters
    ----------
    record : RunRecord
        The run.
    path : str or pathlib.Path
        File to write.

    Returns
    -------
    pathlib.Path
        The written file.

    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    header = ['k', 't'] + [c for name in SERIES_WIDTHS for c in COLUMN_NAMES[name]]
    table = np.column_stack([np.arange(record.n_steps), record.t]
                            + [getattr(record, name) for name in SERIES_WIDTHS])
    fmt = ['%d'] + ['%.17g'] * (table.shape[1] - 1)
    np.savetxt(path, table, fmt=fmt, delimiter=',', header=','.join(header), comments='')
    return path


def write_series_npz(record: RunRecord, path: Union[str, Path]) -> Path:
    """
    Write the record's arrays exactly, with ``meta`` as a JSON string.

    Parameters
    ----------
    record : RunRecord
        The run.
    path : str or pathlib.Path
        File to write (``.npz``).

    Returns
    -------
    pathlib.Path
        The written file.

    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {name: getattr(record, name) for name in SERIES_WIDTHS}
    np.savez_compressed(path, t=record.t, dt=np.float64(record.dt),
                        meta=np.array(json.dumps(_jsonable(record.meta))), **arrays)
    return path


def read_series_npz(path: Union[str, Path]) -> RunRecord:
    """
    Read a record written by :func:`write_series_npz`.

    Parameters
    ----------
    path : str or pathlib.Path
        The ``.npz`` file.

    Returns
    -------
    RunRecord
        The record (meta as decoded JSON).

    """
    with np.load(Path(path), allow_pickle=False) as data:
        arrays = {name: data[name] for name in SERIES_WIDTHS}
        return RunRecord(dt=float(data['dt']), t=data['t'], meta=json.loads(str(data['meta'])),
                         **arrays)


def write_scenario_outputs(record: RunRecord, directory: Union[str, Path],
                           plots: bool = True) -> Dict[str, Path]:
    """
    Write one run's series, meta and (optionally) figures into ``directory``.

    Parameters
    ----------
    record : RunRecord
        The run.
    directory : str or pathlib.Path
        The scenario's output directory (created).
    plots : bool
        Also write state.png, estimation_error.png and parameters.png.

    Returns
    -------
    dict of str to pathlib.Path
        File name -> written path.

    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    written = {
        paths.SERIES_CSV: write_series_csv(record, directory / paths.SERIES_CSV),
        paths.SERIES_NPZ: write_series_npz(record, directory / paths.SERIES_NPZ),
        paths.META_JSON: write_json(record.meta, directory / paths.META_JSON),
    }
    if plots:
        from alqg_ros.experiments import plots as figures  # matplotlib only when plotting
        written[paths.STATE_PNG] = figures.plot_state(record, directory / paths.STATE_PNG)
        written[paths.ESTIMATION_PNG] = figures.plot_estimation_error(
            record, directory / paths.ESTIMATION_PNG)
        written[paths.PARAMETERS_PNG] = figures.plot_parameters(
            record, directory / paths.PARAMETERS_PNG)
    return written


@dataclasses.dataclass
class OutputSummary:
    """
    What :func:`write_outputs` wrote.

    Attributes
    ----------
    out_dir : pathlib.Path
        Output root.
    metrics : dict
        Scenario name -> metric name -> value (NaN where undefined).
    files : dict
        Scenario name (or ``''`` for the shared files) -> file name -> path.
    table : str
        The Markdown metrics table (as in metrics.md).

    """

    out_dir: Path
    metrics: Dict[str, Dict[str, float]]
    files: Dict[str, Dict[str, Path]]
    table: str


def write_outputs(records: Mapping[str, RunRecord], out_dir: Union[str, Path],
                  plots: bool = True,
                  metrics: Optional[Mapping[str, Mapping[str, float]]] = None,
                  title: str = 'Metrics') -> OutputSummary:
    """
    Write every output of a set of runs (layout in :mod:`alqg_ros.experiments.paths`).

    Parameters
    ----------
    records : mapping of str to RunRecord
        Scenario name -> run, in the order the tables should show them.
    out_dir : str or pathlib.Path
        Output root (created).
    plots : bool
        Write the figures too (False: series, meta and metrics only).
    metrics : mapping, optional
        Precomputed metrics per scenario (default: :func:`compute_metrics` of each record).
    title : str
        Heading of metrics.md.

    Returns
    -------
    OutputSummary
        Metrics, written files and the Markdown table.

    Raises
    ------
    InputTypeError
        If a value of ``records`` is not a RunRecord.
    ScenarioError
        If a scenario name is not a plain file name.

    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    all_metrics: Dict[str, Dict[str, float]] = {}
    files: Dict[str, Dict[str, Path]] = {}
    for name, record in records.items():
        if not isinstance(record, RunRecord):
            raise InputTypeError(f'records[{name!r}] must be a RunRecord, '
                                 f'got {type(record).__name__}')
        directory = paths.scenario_dir(out_dir, name)
        files[name] = write_scenario_outputs(record, directory, plots=plots)
        all_metrics[name] = dict(metrics[name]) if metrics is not None else compute_metrics(
            record)
    table = metrics_table(all_metrics, definitions=METRIC_DEFINITIONS)
    files[''] = {
        paths.METRICS_JSON: write_json(all_metrics, out_dir / paths.METRICS_JSON),
    }
    md_path = out_dir / paths.METRICS_MD
    md_path.write_text(f'# {title}\n\n{table}', encoding='utf-8')
    files[''][paths.METRICS_MD] = md_path
    return OutputSummary(out_dir=out_dir, metrics=all_metrics, files=files, table=table)
