"""
Read a recorded bag back into a :class:`alqg_ros.core.run_record.RunRecord`.

Messages are decoded with ``mcap_ros2`` from the schemas stored in the bag (no rclpy and no
installed message packages needed). Alignment follows ``docs/architecture.md``, exactly as the
live monitor (``alqg_ros.ros.graph_monitor``) does it:

- stamped series (``y``, ``x_true``, ``x_hat``, ``r``) are keyed by the step
  ``k = stamp_ns // dt_ns`` (:func:`alqg_ros.core.timebase.step_from_stamp_ns`);
- unstamped arrays pair by order with the stamped message their publisher sends in the same
  callback: the i-th ``command`` and ``param_estimates`` with the i-th ``state_estimate``, the
  i-th ``ground_truth/params`` with the i-th ``ground_truth/joint_states`` (per-topic order in
  the file is receive order, which a reliable channel keeps equal to publish order).

The run has ``N`` = the number of consecutive controller steps ``0, 1, ...`` in the bag; every
other series must cover them, otherwise :class:`BagFormatError` names the series and the gap.
``dt`` comes from ``custom_data['alqg.dt']`` when the recorder was given it, else from the
smallest stamp increment of the state estimates.
"""

import os
from typing import Dict, List, Optional, Sequence, Tuple

from alqg_ros.bag.errors import BagFormatError, MissingTopicsError
from alqg_ros.bag.recovery import find_storage_file
from alqg_ros.core.run_record import RunRecord, RunRecordBuilder
from alqg_ros.core.timebase import NANOSECONDS_PER_SECOND, step_from_stamp_ns, step_time
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import yaml


#: Joint order of the state vectors.
JOINT_NAMES = ('right_wheel_joint', 'left_wheel_joint')

#: RunRecord series -> topic (relative to the namespace) it is read from.
SERIES_TOPICS = {
    'x_true': 'ground_truth/joint_states',
    'y': 'joint_states',
    'x_hat': 'state_estimate',
    'r': 'reference',
    'u': 'command',
    'theta_hat': 'param_estimates',
    'theta_true': 'ground_truth/params',
}


def required_topics(namespace: str = '/alqg') -> Dict[str, str]:
    """
    Return series -> absolute topic name under ``namespace``.

    Parameters
    ----------
    namespace : str
        Namespace of the graph's topics.

    Returns
    -------
    dict
        Series name -> topic.

    """
    base = '/' + namespace.strip('/')
    return {name: f'{base}/{rel}' if base != '/' else f'/{rel}'
            for name, rel in SERIES_TOPICS.items()}


def read_metadata(bag: str) -> Optional[dict]:
    """
    Return ``rosbag2_bagfile_information`` of a bag directory (``None`` without metadata.yaml).

    Parameters
    ----------
    bag : str
        Bag directory or ``.mcap`` file.

    Returns
    -------
    dict or None
        The mapping.

    """
    directory = bag if os.path.isdir(bag) else os.path.dirname(bag)
    path = os.path.join(directory, 'metadata.yaml')
    if not os.path.exists(path):
        return None
    with open(path, encoding='utf-8') as stream:
        return (yaml.safe_load(stream) or {}).get('rosbag2_bagfile_information')


def bag_topics(bag: str) -> Dict[str, str]:
    """
    Return topic -> type of the channels in a bag's MCAP file.

    Parameters
    ----------
    bag : str
        Bag directory or ``.mcap`` file.

    Returns
    -------
    dict
        Topic name -> ``pkg/msg/Type``.

    """
    path = find_storage_file(bag)
    hint = ('(recorder killed before it finished?) recover it with alqg report --recover or '
            'alqg_ros.bag.recover()')
    try:
        with open(path, 'rb') as stream:
            summary = make_reader(stream).get_summary()
    except Exception as error:  # noqa: B902 - mcap raises several types on a damaged file
        raise BagFormatError(f'{path!r} has no readable MCAP summary ({error}); {hint}') from None
    if summary is None:
        raise BagFormatError(f'{path!r} has no MCAP summary; {hint}')
    return {ch.topic: summary.schemas[ch.schema_id].name for ch in summary.channels.values()}


def _ns(stamp) -> int:
    return int(stamp.sec) * NANOSECONDS_PER_SECOND + int(stamp.nanosec)


def _state(msg, topic: str) -> np.ndarray:
    names = tuple(msg.name)
    if names and names != JOINT_NAMES:
        raise BagFormatError(f'{topic}: joint names must be {list(JOINT_NAMES)}, got {names}')
    if len(msg.velocity) != 2 or len(msg.effort) != 2:
        raise BagFormatError(f'{topic}: expected 2 velocities and 2 efforts, got '
                             f'{len(msg.velocity)} and {len(msg.effort)}')
    return np.array(list(msg.velocity) + list(msg.effort), dtype=np.float64)


def _setpoint(msg, topic: str) -> np.ndarray:
    if len(msg.velocity) != 2:
        raise BagFormatError(f'{topic}: expected 2 velocities, got {len(msg.velocity)}')
    return np.array(list(msg.velocity), dtype=np.float64)


def _array(msg, width: int, topic: str) -> np.ndarray:
    if len(msg.data) != width:
        raise BagFormatError(f'{topic}: expected {width} values, got {len(msg.data)}')
    return np.array(list(msg.data), dtype=np.float64)


def _infer_dt_ns(stamps: Sequence[int], topic: str) -> int:
    unique = np.unique(np.asarray(stamps, dtype=np.int64))
    steps = np.diff(unique)
    if steps.size == 0 or steps.min() <= 0:
        raise BagFormatError(f'cannot infer dt: {topic} has {unique.size} distinct stamps')
    return int(steps.min())


def read_run_record(bag: str, namespace: str = '/alqg', dt: Optional[float] = None,
                    name: Optional[str] = None) -> RunRecord:
    """
    Rebuild the run recorded in ``bag``.

    Parameters
    ----------
    bag : str
        Bag directory (or its ``.mcap`` file).
    namespace : str
        Namespace of the graph's topics.
    dt : float, optional
        Control period in s (default: ``custom_data['alqg.dt']``, else inferred from stamps).
    name : str, optional
        Scenario name for ``meta['scenario']`` (default: ``custom_data['alqg.scenario']``,
        else the bag directory name).

    Returns
    -------
    RunRecord
        Steps ``0 .. N-1``; ``meta`` names the bag, its topics' message counts and how dt
        was found.

    Raises
    ------
    MissingTopicsError
        If topics needed for the record are absent (all of them are named).
    BagFormatError
        If a series has gaps, or a message has the wrong shape.

    """
    topics = required_topics(namespace)
    available = bag_topics(bag)
    missing = sorted(t for t in topics.values() if t not in available)
    if missing:
        raise MissingTopicsError(f'bag {bag!r} lacks topics needed for a report: '
                                 f'{", ".join(missing)}')
    info = read_metadata(bag) or {}
    custom = info.get('custom_data') or {}
    by_topic: Dict[str, List] = {t: [] for t in topics.values()}
    with open(find_storage_file(bag), 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, _, decoded in reader.iter_decoded_messages(
                topics=list(topics.values()), log_time_order=False):
            by_topic[channel.topic].append(decoded)

    dt_source = 'argument'
    if dt is None and 'alqg.dt' in custom:
        dt, dt_source = float(custom['alqg.dt']), 'custom_data'
    if dt is None:
        stamps = [_ns(m.header.stamp) for m in by_topic[topics['x_hat']]]
        dt = _infer_dt_ns(stamps, topics['x_hat']) / NANOSECONDS_PER_SECOND
        dt_source = 'stamps'
    series: Dict[str, Dict[int, np.ndarray]] = {key: {} for key in topics}

    def stamped(key: str, convert) -> List[int]:
        order = []
        for msg in by_topic[topics[key]]:
            k = step_from_stamp_ns(_ns(msg.header.stamp), dt)
            series[key][k] = convert(msg, topics[key])
            order.append(k)
        return order

    truth_steps = stamped('x_true', _state)
    stamped('y', _state)
    estimate_steps = stamped('x_hat', _state)
    stamped('r', _setpoint)
    for key, anchor, width in (('u', estimate_steps, 2), ('theta_hat', estimate_steps, 3),
                               ('theta_true', truth_steps, 3)):
        for k, msg in zip(anchor, by_topic[topics[key]]):
            series[key][k] = _array(msg, width, topics[key])

    n_steps = 0
    while n_steps in series['x_hat']:
        n_steps += 1
    if n_steps == 0:
        raise BagFormatError(f'bag {bag!r}: {topics["x_hat"]} has no message for step 0')
    gaps = []
    for key, values in series.items():
        absent = [k for k in range(n_steps) if k not in values]
        if absent:
            gaps.append(f'{topics[key]} ({key}) lacks {len(absent)} of steps 0..{n_steps - 1}, '
                        f'first {absent[:5]}')
    if gaps:
        raise BagFormatError(f'bag {bag!r} is incomplete: ' + '; '.join(gaps))
    builder = RunRecordBuilder(dt, capacity=n_steps)
    for k in range(n_steps):
        builder.append(step_time(k, dt), **{key: series[key][k] for key in series})
    bag_dir = bag if os.path.isdir(bag) else os.path.dirname(bag)
    meta = {
        'source': 'bag',
        'bag': os.path.abspath(bag_dir),
        'scenario': name or custom.get('alqg.scenario') or os.path.basename(
            os.path.normpath(bag_dir)),
        'n_steps': n_steps,
        'dt': dt,
        'dt_source': dt_source,
        'message_counts': {t: len(v) for t, v in by_topic.items()},
        'custom_data': dict(custom),
    }
    return builder.build(meta=meta)


def read_run_records(bags: Sequence[str], namespace: str = '/alqg') -> Tuple[Dict[str, RunRecord],
                                                                             List[str]]:
    """
    Read several bags; names come from each record's ``meta['scenario']``, made unique.

    Parameters
    ----------
    bags : sequence of str
        Bag directories.
    namespace : str
        Namespace of the topics.

    Returns
    -------
    records : dict
        Name -> record, in the order given.
    names : list of str
        The names used.

    """
    records: Dict[str, RunRecord] = {}
    for bag in bags:
        record = read_run_record(bag, namespace=namespace)
        base = str(record.meta['scenario'])
        name, i = base, 2
        while name in records:
            name, i = f'{base}_{i}', i + 1
        records[name] = record
    return records, list(records)
