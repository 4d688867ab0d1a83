"""
``alqg compare``: every experiment with every adapter, offline, side by side (issue 5).

Each experiment file is run once per adapter kind with everything else unchanged (the same
:func:`~alqg_ros.core.simulation.run_offline`, truth, noise seed, controller options and
adapter options; only ``adapter.kind`` is replaced). The command writes

- ``comparison.md``: one Markdown table, a row per (experiment, adapter), with the metrics of
  :func:`~alqg_ros.core.metrics.compute_metrics` that issue 5's targets name and the ratios
  to the oracle of the same experiment;
- ``comparison.json``: every metric of every run, the extra metrics of
  :data:`EXTRA_METRICS` and the resolved configuration of each run;
- ``<experiment>.png``: wheel rates against the set-point, the right command and the three
  parameter estimates against the truth, the adapters overlaid.

Examples
--------
::

    alqg compare --out out/compare                       # every scenario in config/
    alqg compare --experiments adapted,step_change --adapters paper,rls,oracle --out out/c

"""

import argparse
import dataclasses
import json
from pathlib import Path
import sys
from typing import Dict, List, Mapping, Optional, Sequence

from alqg_ros.cli.compare_plant import with_plant_kind, write_plant_comparison
from alqg_ros.core.adapters import adapter_kinds, AdapterConfig, make_adapter
from alqg_ros.core.errors import AlqgError, ParameterError, ScenarioError
from alqg_ros.core.metrics import compute_metrics
from alqg_ros.core.model import PARAM_NAMES
from alqg_ros.core.run_record import RunRecord
from alqg_ros.core.scenario import Scenario, scenario_config
from alqg_ros.core.simulation import run_offline
import numpy as np


#: Adapter kinds compared by default, in table order.
DEFAULT_ADAPTERS = ('none', 'paper', 'rls', 'noise_aware', 'supervised', 'joint_ekf', 'oracle')

#: The adapter that is safe by construction (issue 11): the supervisor around noise_aware.
SAFE_ADAPTER = 'supervised'

#: Adapters whose issue-11 targets the family summary checks: the best shipped one by the
#: table (noise_aware) and the supervised one.
TARGET_ADAPTERS = ('noise_aware', SAFE_ADAPTER)

#: Issue 11's targets on every draw of every family: RMS at most these multiples of none's
#: and of the oracle's.
TARGET_VS_NONE = 1.02
TARGET_VS_ORACLE = 1.10

#: Relative accuracy of the "estimates within x % of the truth" time.
CONVERGENCE_BAND = 0.05

#: Smallest oracle steady-state error used as the denominator of ``ss_vs_oracle``, rad/s.
#: With a constant truth the oracle's feedforward is exact and its steady-state error is
#: ~1e-6 rad/s, so a plain ratio would turn differences far below any encoder's resolution
#: into factors of hundreds; 1e-4 rad/s is 1e-4 of the square wave's 1 rad/s step.
SS_RATIO_FLOOR = 1e-4

#: Metrics added to those of compute_metrics, with their definitions.
EXTRA_METRICS = {
    **{f'rms_parameter_error_{name}': f'RMS of ({name}_hat - {name}_true) over the run, '
       f'divided by the nominal {name} (issue 5: at most 0.2 for time-varying truth)'
       for name in PARAM_NAMES},
    'convergence_time': 'first time from which every estimate stays within 5 % of the truth '
                        'to the end of the run, s (NaN: never)',
    'saturated_fraction': 'fraction of samples with a command at the voltage limit (0 without '
                          'a limit)',
    'estimates_in_bounds': '1 if every estimate stayed within the adapter bounds, else 0',
    'estimates_finite': '1 if every estimate stayed finite, else 0',
}

#: Columns of the Markdown table: (metric key, header).
TABLE_COLUMNS = (
    ('rms_tracking_error', 'RMS err [rad/s]'),
    ('rms_vs_oracle', 'RMS / oracle'),
    ('steady_state_error', 'SS err [rad/s]'),
    ('ss_vs_oracle', 'SS / oracle'),
    ('overshoot', 'overshoot [%]'),
    ('peak_voltage', 'peak |u| [V]'),
    ('rms_parameter_error_k_f', 'RMS k_f err / nom'),
    ('rms_parameter_error_k_bw_r', 'RMS k_bw_r err / nom'),
    ('rms_parameter_error_k_bw_l', 'RMS k_bw_l err / nom'),
    ('convergence_time', 't within 5 % [s]'),
    ('saturated_fraction', 'saturated'),
)


def with_adapter(scenario: Scenario, kind: str) -> Scenario:
    """
    Return ``scenario`` with only its adapter kind replaced.

    Parameters
    ----------
    scenario : Scenario
        The experiment as loaded from its file.
    kind : str
        Adapter kind (``'none'``, ``'paper'``, ``'rls'``, ``'oracle'``).

    Returns
    -------
    Scenario
        The same experiment; gamma, bounds and options of the file's adapter are kept.

    Raises
    ------
    ParameterError
        If the kind is unknown or the file's options are invalid for it.

    """
    adapter = scenario.controller.adapter
    options = adapter.options
    if kind != adapter.kind:
        options = {}  # the file's options belong to another kind; use this kind's defaults
    new_adapter = AdapterConfig(kind=kind, gamma=adapter.gamma, bounds=adapter.bounds,
                                friction_error=adapter.friction_error, options=options)
    make_adapter(new_adapter, scenario.controller.constants)
    controller = dataclasses.replace(scenario.controller, adapter=new_adapter)
    return dataclasses.replace(scenario, controller=controller)


def extra_metrics(record: RunRecord, scenario: Scenario) -> Dict[str, float]:
    """
    Compute the metrics of :data:`EXTRA_METRICS` for one run.

    Parameters
    ----------
    record : RunRecord
        The run.
    scenario : Scenario
        The scenario it ran (nominal parameters, bounds, voltage limit).

    Returns
    -------
    dict of str to float
        One value per key of :data:`EXTRA_METRICS`.

    """
    nominal = np.asarray(scenario.plant.truth.nominal)
    error = record.theta_hat - record.theta_true
    out: Dict[str, float] = {}
    for i, name in enumerate(PARAM_NAMES):
        out[f'rms_parameter_error_{name}'] = float(
            np.sqrt(np.mean(np.square(error[:, i]))) / nominal[i])
    scale = np.maximum(np.abs(record.theta_true), 1e-12)
    inside = np.all(np.abs(error) <= CONVERGENCE_BAND * scale, axis=1)
    outside = np.flatnonzero(~inside)
    if outside.size == 0:
        out['convergence_time'] = float(record.t[0])
    elif outside[-1] + 1 < record.n_steps:
        out['convergence_time'] = float(record.t[outside[-1] + 1])
    else:
        out['convergence_time'] = float('nan')
    limit = scenario.controller.voltage_limit
    if limit is None:
        out['saturated_fraction'] = 0.0
    else:
        at_limit = np.abs(record.u) >= limit * (1.0 - 1e-12)
        out['saturated_fraction'] = float(np.mean(np.any(at_limit, axis=1)))
    theta = record.theta_hat
    finite = bool(np.all(np.isfinite(theta)))
    out['estimates_finite'] = float(finite)
    if scenario.controller.adapter.kind == 'oracle':
        out['estimates_in_bounds'] = float('nan')  # the truth, not an estimate
    else:
        bounds = scenario.controller.adapter.bounds
        in_bounds = finite and bool(np.all((theta >= bounds.lower) & (theta <= bounds.upper)))
        out['estimates_in_bounds'] = float(in_bounds)
    return out


def compare(scenarios: Sequence[Scenario], adapters: Sequence[str] = DEFAULT_ADAPTERS,
            keep_records: bool = True) -> Dict[str, Dict[str, Dict[str, object]]]:
    """
    Run every scenario with every adapter.

    Parameters
    ----------
    scenarios : sequence of Scenario
        The experiments.
    adapters : sequence of str
        Adapter kinds.
    keep_records : bool
        Keep the run records in the result (for figures).

    Returns
    -------
    dict
        ``result[experiment][adapter]`` holds ``metrics`` (dict), ``config`` (the resolved
        scenario as a dict) and, if kept, ``record``. When ``'oracle'`` is among the adapters,
        ``rms_vs_oracle`` and ``ss_vs_oracle`` (denominator at least
        :data:`SS_RATIO_FLOOR`) are added to every run's metrics.

    """
    result: Dict[str, Dict[str, Dict[str, object]]] = {}
    for scenario in scenarios:
        if scenario.name in result:
            raise ParameterError(f'experiment {scenario.name!r} is selected twice')
        runs: Dict[str, Dict[str, object]] = {}
        for kind in adapters:
            variant = with_adapter(scenario, kind)
            record = run_offline(variant)
            metrics = dict(compute_metrics(record))
            metrics.update(extra_metrics(record, variant))
            metrics['riccati_failures'] = float(record.meta.get('riccati_failures', 0))
            entry: Dict[str, object] = {'metrics': metrics, 'config': scenario_config(variant)}
            if keep_records:
                entry['record'] = record
            runs[kind] = entry
        if 'oracle' in runs:
            oracle = runs['oracle']['metrics']
            for entry in runs.values():
                metrics = entry['metrics']
                metrics['rms_vs_oracle'] = _ratio(metrics['rms_tracking_error'],
                                                  oracle['rms_tracking_error'])
                metrics['ss_vs_oracle'] = _ratio(
                    metrics['steady_state_error'],
                    max(oracle['steady_state_error'], SS_RATIO_FLOOR))
        result[scenario.name] = runs
    return result


def same_runs(scenarios: Sequence[Scenario]) -> Dict[str, str]:
    """
    Find experiments that differ from an earlier one only in their adapter kind.

    With the adapter kind replaced, such experiments give identical runs (for example the
    paper's ``time_varying`` and ``time_varying_adapted``).

    Parameters
    ----------
    scenarios : sequence of Scenario
        The experiments, in order.

    Returns
    -------
    dict of str to str
        Name of each duplicate -> name of the first experiment it repeats.

    """
    seen: Dict[str, str] = {}
    duplicates: Dict[str, str] = {}
    for scenario in scenarios:
        config = scenario_config(scenario)
        for key in ('name', 'description'):
            config.pop(key, None)
        config['adapter'] = {k: v for k, v in config['adapter'].items() if k != 'kind'}
        key = json.dumps(config, sort_keys=True, default=repr)
        if key in seen:
            duplicates[scenario.name] = seen[key]
        else:
            seen[key] = scenario.name
    return duplicates


def _ratio(value: float, reference: float) -> float:
    """Return ``value / reference`` (NaN when the reference is zero or not finite)."""
    if not np.isfinite(reference) or reference == 0.0:
        return float('nan')
    return float(value / reference)


def _cell(value: object) -> str:
    """Format one table cell (4 significant digits, n/a for NaN and missing)."""
    if value is None:
        return 'n/a'
    value = float(value)
    if not np.isfinite(value):
        return 'n/a'
    return f'{value:.4g}'


def comparison_markdown(result: Mapping[str, Mapping[str, Mapping[str, object]]]) -> str:
    """
    Return the comparison as one Markdown table (a row per experiment and adapter).

    Parameters
    ----------
    result : mapping
        The output of :func:`compare`.

    Returns
    -------
    str
        Markdown text ending in a newline, with a list of column definitions beneath.

    """
    headers = ['experiment', 'adapter'] + [header for _, header in TABLE_COLUMNS]
    lines = ['| ' + ' | '.join(headers) + ' |', '|' + ' --- |' * len(headers)]
    for experiment, runs in result.items():
        for kind, entry in runs.items():
            metrics = entry['metrics']
            cells = [experiment, kind] + [_cell(metrics.get(key)) for key, _ in TABLE_COLUMNS]
            lines.append('| ' + ' | '.join(cells) + ' |')
    lines.append('')
    lines.append('Columns: RMS err and SS err are `rms_tracking_error` and `steady_state_error` '
                 'of docs/metrics.md (true wheel rates); "/ oracle" divides by the oracle run '
                 'of the same experiment (SS: by max(oracle, 1e-4 rad/s)); "RMS x err / nom" '
                 'is the RMS of the estimate minus the truth over the run divided by the '
                 'nominal value; "t within 5 %" is the '
                 'first time from which all three estimates stay within 5 % of the truth '
                 '(n/a: never); "saturated" is the fraction of steps at the voltage limit.')
    return '\n'.join(lines) + '\n'


def plot_comparison(runs: Mapping[str, Mapping[str, object]], path: Path,
                    title: str) -> Path:
    """
    Write one figure of one experiment with the adapters overlaid.

    Parameters
    ----------
    runs : mapping
        ``adapter -> entry`` of :func:`compare` (with records).
    path : pathlib.Path
        PNG file to write.
    title : str
        Figure title.

    Returns
    -------
    pathlib.Path
        The written file.

    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    figure = Figure(figsize=(12.0, 6.5), layout='constrained')
    axes = figure.subplots(2, 3, sharex=True)
    first: Optional[RunRecord] = None
    for kind, entry in runs.items():
        record = entry['record']
        first = first if first is not None else record
        axes[0, 0].plot(record.t, record.x_true[:, 0], label=kind, linewidth=1.0)
        axes[0, 1].plot(record.t, record.x_true[:, 1], label=kind, linewidth=1.0)
        axes[0, 2].plot(record.t, record.u[:, 0], label=kind, linewidth=1.0)
        for i in range(3):
            axes[1, i].plot(record.t, record.theta_hat[:, i], label=kind, linewidth=1.0)
    if first is not None:
        for wheel in range(2):
            axes[0, wheel].plot(first.t, first.r[:, wheel], 'k--', linewidth=0.8,
                                label='set-point')
        for i in range(3):
            axes[1, i].plot(first.t, first.theta_true[:, i], 'k--', linewidth=0.8,
                            label='truth')
    labels = ('omega_r [rad/s]', 'omega_l [rad/s]', 'u_r [V]') + tuple(
        f'{name} estimate' for name in PARAM_NAMES)
    for axis, label in zip(axes.flat, labels):
        axis.set_ylabel(label)
        axis.grid(True, linewidth=0.3)
    axes[0, 2].set_yscale('symlog', linthresh=15.0)
    for axis in axes[1]:
        axis.set_xlabel('t [s]')
    axes[0, 0].legend(fontsize=7, loc='lower right')
    axes[1, 0].legend(fontsize=7, loc='upper right')
    figure.suptitle(title)
    path.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(figure)
    figure.savefig(path, dpi=80)
    return path


def family_scenarios(name: str) -> List[Scenario]:
    """
    Return every draw of one experiment family as a scenario (issue 11).

    A family is a sweep spec (:mod:`alqg_ros.sweep.spec`, docs/sweeps.md) in
    ``config/families/``: a base scenario, grid axes and seeded random draws. Each run of the
    spec is one scenario named ``<family>_<run_id>``; the adapter is replaced per run by
    :func:`compare`.

    Parameters
    ----------
    name : str
        Family name (file stem in ``config/families/``) or a path to a spec.

    Returns
    -------
    list of Scenario
        The draws, in run order.

    Raises
    ------
    ScenarioError
        If the family is unknown or its spec or a draw is invalid.

    """
    from alqg_ros.experiments.scenario_file import scenario_from_dict
    from alqg_ros.sweep.sampler import run_inputs
    from alqg_ros.sweep.spec import load_spec
    spec = load_spec(_family_path(name))
    scenarios = []
    for run_id in range(spec.n_runs):
        config = run_inputs(spec.design, run_id).config
        config['name'] = f'{spec.name}_{run_id}'
        scenarios.append(scenario_from_dict(config, source=f'{spec.source} run {run_id}'))
    return scenarios


def family_names() -> List[str]:
    """
    Return the names of the families in ``config/families/`` (first config directory wins).

    Returns
    -------
    list of str
        Sorted file stems.

    """
    from alqg_ros.experiments.scenario_file import config_dirs
    names = set()
    for directory in config_dirs():
        names.update(path.stem for path in (directory / 'families').glob('*.yaml'))
    return sorted(names)


def _family_path(name: str) -> Path:
    """Return the spec file of a family name or path (ScenarioError when there is none)."""
    from alqg_ros.experiments.scenario_file import config_dirs
    path = Path(name)
    if path.suffix in ('.yaml', '.yml') and path.is_file():
        return path
    for directory in config_dirs():
        candidate = directory / 'families' / f'{name}.yaml'
        if candidate.is_file():
            return candidate
    raise ScenarioError(f'unknown family {name!r}; expected one of {family_names()} or a '
                        'path to a sweep spec')


def family_summary(result: Mapping[str, Mapping[str, Mapping[str, object]]],
                   families: Mapping[str, Sequence[str]]) -> Dict[str, Dict[str, Dict]]:
    """
    Reduce the runs of each family to worst cases per adapter.

    Parameters
    ----------
    result : mapping
        The output of :func:`compare` over the families' draws (``'none'`` and ``'oracle'``
        among the adapters).
    families : mapping of str to sequence of str
        Family name -> names of its draws in ``result``.

    Returns
    -------
    dict
        ``summary[family][adapter]`` with ``draws``, ``worst_vs_none``, ``worst_vs_oracle``
        (largest RMS ratios over the draws), ``mean_rms`` and the largest RMS parameter
        errors ``worst_k_f_error`` and ``worst_k_bw_error`` (relative to nominal).

    """
    summary: Dict[str, Dict[str, Dict]] = {}
    for family, draws in families.items():
        kinds = list(result[draws[0]])
        rows: Dict[str, Dict] = {}
        for kind in kinds:
            vs_none, vs_oracle, rms, k_f, k_bw = [], [], [], [], []
            for draw in draws:
                metrics = result[draw][kind]['metrics']
                none = result[draw]['none']['metrics']['rms_tracking_error']
                vs_none.append(_ratio(metrics['rms_tracking_error'], none))
                vs_oracle.append(metrics.get('rms_vs_oracle', float('nan')))
                rms.append(metrics['rms_tracking_error'])
                k_f.append(metrics['rms_parameter_error_k_f'])
                k_bw.append(max(metrics['rms_parameter_error_k_bw_r'],
                                metrics['rms_parameter_error_k_bw_l']))
            rows[kind] = {'draws': len(draws), 'worst_vs_none': float(np.nanmax(vs_none)),
                          'worst_vs_oracle': float(np.nanmax(vs_oracle)),
                          'mean_rms': float(np.mean(rms)), 'worst_k_f_error': max(k_f),
                          'worst_k_bw_error': max(k_bw)}
        summary[family] = rows
    return summary


def family_markdown(summary: Mapping[str, Mapping[str, Mapping[str, float]]]) -> str:
    """
    Return the family summary as Markdown: worst ratios to none and to the oracle per adapter.

    Parameters
    ----------
    summary : mapping
        The output of :func:`family_summary`.

    Returns
    -------
    str
        A table with a row per family and a ``worst / none (worst / oracle)`` cell per
        adapter, then the targets of :data:`TARGET_ADAPTERS`, met or missed per family.

    """
    kinds = list(next(iter(summary.values()))) if summary else []
    lines = ['| family | draws | ' + ' | '.join(kinds) + ' |',
             '| --- | ---: |' + ' ---: |' * len(kinds)]
    for family, rows in summary.items():
        draws = next(iter(rows.values()))['draws']
        cells = [f'{_cell(rows[k]["worst_vs_none"])} ({_cell(rows[k]["worst_vs_oracle"])})'
                 for k in kinds]
        lines.append(f'| {family} | {draws} | ' + ' | '.join(cells) + ' |')
    lines.append('')
    lines.append('Cells: the largest RMS tracking error over the draws divided by no '
                 "adaptation's on the same draw (in brackets: by the oracle's).")
    for target in (k for k in TARGET_ADAPTERS if k in kinds):
        lines.append('')
        lines.append(f'Targets of issue 11 for `{target}` (at most {TARGET_VS_NONE}x none '
                     f'and {TARGET_VS_ORACLE}x the oracle on every draw):')
        lines.append('')
        for family, rows in summary.items():
            row = rows[target]
            none_ok = row['worst_vs_none'] <= TARGET_VS_NONE
            oracle_ok = row['worst_vs_oracle'] <= TARGET_VS_ORACLE
            lines.append(f'- {family}: vs none {_cell(row["worst_vs_none"])} '
                         f'({"met" if none_ok else "missed"}), vs oracle '
                         f'{_cell(row["worst_vs_oracle"])} '
                         f'({"met" if oracle_ok else "missed"}); worst RMS parameter error '
                         f'k_f {_cell(row["worst_k_f_error"])}, k_bw '
                         f'{_cell(row["worst_k_bw_error"])} of nominal')
    return '\n'.join(lines) + '\n'


def run_families(names: Sequence[str], adapters: Sequence[str], out: Path) -> int:
    """
    Run ``alqg compare --families``: every draw of every family with every adapter.

    Parameters
    ----------
    names : sequence of str
        Family names or spec paths.
    adapters : sequence of str
        Adapter kinds; ``'none'`` and ``'oracle'`` are added when missing (the ratios need
        them).
    out : pathlib.Path
        Output directory: ``families.md`` (summary and the per-draw table) and
        ``families.json`` (the summary, and per draw its configuration, with the adapter of
        the ``'none'`` run, and every adapter's metrics).

    Returns
    -------
    int
        0 on success.

    """
    from alqg_ros.experiments.outputs import write_json
    kinds = list(adapters)
    for needed in ('none', 'oracle'):
        if needed not in kinds:
            kinds.insert(0 if needed == 'none' else len(kinds), needed)
    draws: Dict[str, List[str]] = {}
    scenarios: List[Scenario] = []
    for name in names:
        members = family_scenarios(name)
        draws[Path(name).stem] = [s.name for s in members]
        scenarios.extend(members)
    result = compare(scenarios, kinds, keep_records=False)
    summary = family_summary(result, draws)
    text = ('# Experiment families (issue 11)\n\n' + family_markdown(summary)
            + '\n## Every draw\n\n' + comparison_markdown(result))
    out.mkdir(parents=True, exist_ok=True)
    (out / 'families.md').write_text(text, encoding='utf-8')
    write_json({'adapters': kinds, 'families': draws, 'summary': summary,
                'draws': {name: {'config': runs['none']['config'],
                                 'metrics': {kind: entry['metrics']
                                             for kind, entry in runs.items()}}
                          for name, runs in result.items()}}, out / 'families.json')
    print(family_markdown(summary), end='')
    print(f'alqg compare: wrote {out / "families.md"} and families.json')
    return 0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """
    Add the options of ``alqg compare`` to ``parser``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The subcommand's parser.

    """
    parser.add_argument('--experiments', default='every', metavar='NAMES|every|all',
                        help="comma-separated scenario names or paths; 'all' for the paper's "
                             "five, 'every' (default) for every scenario in config/")
    parser.add_argument('--adapters', default=','.join(DEFAULT_ADAPTERS), metavar='KINDS',
                        help='comma-separated adapter kinds (default: '
                             + ','.join(DEFAULT_ADAPTERS) + ')')
    parser.add_argument('--out', default='out/compare', metavar='DIR',
                        help='output directory (default: out/compare)')
    parser.add_argument('--no-plots', action='store_true', help='skip the PNG figures')
    parser.add_argument('--families', default=None, metavar='NAMES|all',
                        help='run the experiment families of config/families/ (comma-separated '
                             "names or spec paths, 'all' for every one) instead of the "
                             'experiments; writes families.md and families.json')
    parser.add_argument('--plant', default=None, metavar='KIND',
                        help='run every experiment on this plant kind (model or mujoco); with '
                             'mujoco also write plant_comparison.md: each run against the same '
                             'configuration on the model plant (alqg_ros/cli/compare_plant.py)')


def _parse_adapters(text: str) -> List[str]:
    """Split and check the adapter list (ParameterError on an empty or unknown entry)."""
    known = adapter_kinds()
    kinds = [part.strip() for part in text.split(',') if part.strip()]
    if not kinds:
        raise ParameterError(f'--adapters needs at least one kind, got {text!r}')
    unknown = [kind for kind in kinds if kind not in known]
    if unknown:
        raise ParameterError(f'--adapters: unknown kind(s) {unknown}; expected some of '
                             f'{list(known)}')
    return kinds


def run(args: argparse.Namespace) -> int:
    """
    Run ``alqg compare``.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options (see :func:`add_arguments`).

    Returns
    -------
    int
        0 on success, 2 when an experiment or adapter cannot be loaded.

    """
    from alqg_ros.experiments.outputs import write_json
    from alqg_ros.experiments.scenario_file import resolve_scenarios, scenario_names
    try:
        adapters = _parse_adapters(args.adapters)
        families = getattr(args, 'families', None)
        if families:
            names = family_names() if families == 'all' else [
                name for name in families.split(',') if name]
            return run_families(names, adapters, Path(args.out))
        selection = args.experiments
        if selection == 'every':
            selection = ','.join(scenario_names())
        scenarios = resolve_scenarios(selection)
        plant = getattr(args, 'plant', None)
        if plant is not None:
            scenarios = [with_plant_kind(s, plant) for s in scenarios]
        duplicates = same_runs(scenarios)
        scenarios = [s for s in scenarios if s.name not in duplicates]
        out = Path(args.out)
        if plant is not None and plant != 'model':
            out.mkdir(parents=True, exist_ok=True)
            write_plant_comparison(scenarios, adapters, plant, out)
        result = compare(scenarios, adapters, keep_records=not args.no_plots)
    except AlqgError as error:
        print(f'alqg compare: {error}', file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    table = comparison_markdown(result)
    for name, first in duplicates.items():
        table += (f'\n`{name}` is `{first}` with another adapter kind: with the kind replaced '
                  'the runs are identical, so it is not repeated.\n')
    (out / 'comparison.md').write_text(table, encoding='utf-8')
    write_json({'adapters': adapters, 'extra_metric_definitions': EXTRA_METRICS,
                'same_as': duplicates,
                'experiments': {name: {kind: {'metrics': entry['metrics'],
                                              'config': entry['config']}
                                       for kind, entry in runs.items()}
                                for name, runs in result.items()}},
               out / 'comparison.json')
    if not args.no_plots:
        for scenario in scenarios:
            plot_comparison(result[scenario.name], out / f'{scenario.name}.png',
                            f'{scenario.name}: {scenario.description}')
    print(table, end='')
    print(f'alqg compare: wrote {out / "comparison.md"}, comparison.json'
          + ('' if args.no_plots else f' and {len(scenarios)} figures'))
    return 0
