"""
The Markdown summary of a sweep: statuses, the judged metric per adapter, the worst runs.

The worst runs are listed with everything that reproduces them: run id, noise seed, sample,
swept inputs, and the command ``alqg sim --from-sweep DIR --row RUN_ID`` that re-runs one
offline with the same metrics bit for bit.
"""

from collections import Counter
import math
from pathlib import Path
from typing import Any, Dict, List, Union

from alqg_ros.sweep.figures import FINISHED
from alqg_ros.sweep.runner import INPUT_PREFIX, STATUSES
from alqg_ros.sweep.spec import SweepSpec
from alqg_ros.sweep.table import input_columns
import numpy as np
import pyarrow as pa


#: Rows in the table of worst runs.
WORST_ROWS = 10
SUMMARY_MD = 'summary.md'


def _number(value: Any) -> str:
    if isinstance(value, float):
        return 'NaN' if math.isnan(value) else f'{value:.4g}'
    return str(value)


def adapter_statistics(table: pa.Table, metric: str) -> List[Dict[str, Any]]:
    """
    Return per adapter: runs, runs not ok, and quantiles of the metric over finished runs.

    Parameters
    ----------
    table : pyarrow.Table
        The sweep's rows.
    metric : str
        The judged metric.

    Returns
    -------
    list of dict
        ``adapter``, ``runs``, ``not_ok``, ``failure_rate``, ``median``, ``p90``, ``max``
        (NaN without finished runs), in order of first appearance.

    """
    kinds = table.column('adapter_kind').to_pylist()
    status = np.asarray(table.column('status').to_pylist(), dtype=object)
    values = np.asarray(table.column(metric).to_numpy(zero_copy_only=False), dtype=float)
    out = []
    for kind in dict.fromkeys(kinds):
        mask = np.asarray([k == kind for k in kinds])
        finished = values[mask & np.isin(status, FINISHED) & np.isfinite(values)]
        stats = (np.median(finished), np.quantile(finished, 0.9), finished.max()) \
            if finished.size else (math.nan,) * 3
        not_ok = int(np.sum(status[mask] != 'ok'))
        out.append({'adapter': kind, 'runs': int(mask.sum()), 'not_ok': not_ok,
                    'failure_rate': not_ok / max(1, int(mask.sum())),
                    'median': float(stats[0]), 'p90': float(stats[1]), 'max': float(stats[2])})
    return out


def worst_runs(table: pa.Table, metric: str, count: int = WORST_ROWS) -> List[Dict[str, Any]]:
    """
    Return the worst runs: those without a finite metric first, then by metric, descending.

    Parameters
    ----------
    table : pyarrow.Table
        The sweep's rows.
    metric : str
        The judged metric.
    count : int
        How many.

    Returns
    -------
    list of dict
        Rows (without the ``scenario`` JSON).

    """
    values = np.asarray(table.column(metric).to_numpy(zero_copy_only=False), dtype=float)
    key = np.where(np.isfinite(values), values, np.inf)
    order = np.argsort(-key, kind='stable')[:count]
    rows = table.drop_columns(['scenario']).take(pa.array(order, type=pa.int64())).to_pylist()
    return rows


def summary_markdown(table: pa.Table, spec: SweepSpec, out_dir: Union[str, Path]) -> str:
    """
    Write the summary of a sweep as Markdown.

    Parameters
    ----------
    table : pyarrow.Table
        The sweep's rows (merged).
    spec : SweepSpec
        The sweep.
    out_dir : str or pathlib.Path
        Its out dir (named in the reproduce commands).

    Returns
    -------
    str
        The Markdown text.

    """
    metric = spec.failure.metric
    counts = Counter(table.column('status').to_pylist())
    lines = [f'# Sweep {spec.name}', '']
    if spec.description:
        lines += [spec.description, '']
    lines += [f'Spec `{spec.source}`, base scenario `{spec.base_name}`, '
              f'{table.num_rows} of {spec.n_runs} runs in the table.',
              f'A run has failed when `{metric}` > {spec.failure.above:g} and has diverged '
              f'when it exceeds {spec.failure.diverged_above:g} or a metric is not finite.', '',
              '| status | runs |', '| --- | ---: |']
    lines += [f'| {status} | {counts.get(status, 0)} |' for status in STATUSES]
    lines += ['', f'## {metric} per adapter (finished runs)', '',
              '| adapter | runs | not ok | failure rate | median | p90 | max |',
              '| --- | ---: | ---: | ---: | ---: | ---: | ---: |']
    for row in adapter_statistics(table, metric):
        lines.append(f'| {row["adapter"]} | {row["runs"]} | {row["not_ok"]} | '
                     f'{100 * row["failure_rate"]:.1f} % | {_number(row["median"])} | '
                     f'{_number(row["p90"])} | {_number(row["max"])} |')
    shown = (INPUT_PREFIX + 'adapter.kind', INPUT_PREFIX + 'noise.seed')   # own columns
    inputs = [name for name in input_columns(table.schema) if name not in shown]
    header = ['run', 'adapter', 'status', metric, 'noise seed', 'sample'] + [
        name[len(INPUT_PREFIX):] for name in inputs]
    lines += ['', f'## Worst {WORST_ROWS} runs', '',
              f'Re-run one offline: `alqg sim --from-sweep {out_dir} --row RUN --out DIR` '
              '(the same metrics, bit for bit).', '',
              '| ' + ' | '.join(header) + ' |', '|' + ' --- |' * len(header)]
    for row in worst_runs(table, metric):
        cells = [row['run_id'], row['adapter_kind'], row['status'], row[metric],
                 row['noise_seed'], row['sample']] + [row[name] for name in inputs]
        lines.append('| ' + ' | '.join(_number(cell) for cell in cells) + ' |')
    errors = Counter(row['error'] for row in table.select(['error']).to_pylist()
                     if row['error'])
    if errors:
        lines += ['', '## Errors', '', '| runs | error |', '| ---: | --- |']
        for text, number in errors.most_common(5):
            lines.append(f'| {number} | {" ".join(text[:300].split()).replace("|", "/")} |')
    return '\n'.join(lines) + '\n'


def write_summary(table: pa.Table, spec: SweepSpec, out_dir: Union[str, Path]) -> Path:
    """
    Write ``DIR/summary.md``.

    Parameters
    ----------
    table : pyarrow.Table
        The sweep's rows (merged).
    spec : SweepSpec
        The sweep.
    out_dir : str or pathlib.Path
        Its out dir.

    Returns
    -------
    pathlib.Path
        The file.

    """
    path = Path(out_dir) / SUMMARY_MD
    path.write_text(summary_markdown(table, spec, out_dir), encoding='utf-8')
    return path
