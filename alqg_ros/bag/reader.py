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

Wheel joint names (``sensor_msgs/JointState`` entries are read by name, in any order, other
joints ignored, as the nodes read them): from the ``wheel_names`` argument (``alqg report
--wheel-names RIGHT LEFT``), else ``custom_data['alqg.wheel_names']`` (``right,left``, which
``alqg run --record`` writes), else ``right_wheel_joint``/``left_wheel_joint`` when a message
holds them, else the two names of a message holding exactly two, as ``[right, left]``: the
order in which the nodes publish their configured names (:mod:`alqg_ros.ros.joint_names`).
A message that holds neither is left out and counted, and the error that follows names the
joints the bag holds.
"""

from array import array
import os
from typing import Dict, List, Optional, Sequence, Tuple

from alqg_ros.bag.errors import BagFormatError, MissingTopicsError
from alqg_ros.bag.recovery import find_storage_file
from alqg_ros.core.errors import ShapeError
from alqg_ros.core.run_record import RunRecord
from alqg_ros.core.timebase import NANOSECONDS_PER_SECOND, step_from_stamp_ns, step_time
from alqg_ros.ros.joint_names import DEFAULT_JOINTS, WheelJoints
from mcap.reader import make_reader, NonSeekingReader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import yaml


#: Joint order of the state vectors (the default joint names).
JOINT_NAMES = DEFAULT_JOINTS.names

#: custom_data key of the recorded run's wheel joint names (``right,left``).
WHEEL_NAMES_KEY = 'alqg.wheel_names'

#: The plant's applied commands (stamped), read for ``u`` when the bag has them.
APPLIED_COMMAND_TOPIC = 'applied_command'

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


class _WheelReader:
    """Pick the ``[right, left]`` wheel entries of JointStates by name (see the module doc)."""

    def __init__(self, joints: Optional[WheelJoints]) -> None:
        self.joints = joints
        # name lists seen -> the joints they are read with (a few: a bag holds one robot's)
        self._by_names: Dict[Tuple[str, ...], WheelJoints] = {}
        self.names_seen: List[Tuple[str, ...]] = []

    def _joints_for(self, names: Tuple[str, ...]) -> WheelJoints:
        joints = self._by_names.get(names)
        if joints is None:
            joints = self.joints or DEFAULT_JOINTS
            if (self.joints is None and len(names) == 2
                    and not set(JOINT_NAMES) <= set(names) and names[0] != names[1]):
                joints = WheelJoints([names[0]], [names[1]])
            if len(self._by_names) < 16:
                self._by_names[names] = joints
                self.names_seen.append(names)
        return joints

    def indices(self, msg, topic: str) -> Tuple[int, int]:
        names = tuple(msg.name)
        if not names:
            return (0, 1)
        try:
            return self._joints_for(names).indices(names, topic)
        except ShapeError as error:
            raise BagFormatError(str(error)) from None

    def state(self, msg, topic: str) -> np.ndarray:
        i, j = self.indices(msg, topic)
        count = max(len(msg.name), 2)
        if len(msg.velocity) != count or len(msg.effort) != count:
            raise BagFormatError(f'{topic}: expected {count} velocities and efforts, got '
                                 f'{len(msg.velocity)} and {len(msg.effort)}')
        return np.array([msg.velocity[i], msg.velocity[j], msg.effort[i], msg.effort[j]],
                        dtype=np.float64)

    def setpoint(self, msg, topic: str) -> np.ndarray:
        i, j = self.indices(msg, topic)
        count = max(len(msg.name), 2)
        if len(msg.velocity) != count:
            raise BagFormatError(f'{topic}: expected {count} velocities, got '
                                 f'{len(msg.velocity)}')
        return np.array([msg.velocity[i], msg.velocity[j]], dtype=np.float64)


def wheel_joints_from(wheel_names: Optional[Sequence[str]],
                      custom: Dict[str, object]) -> Optional[WheelJoints]:
    """
    Return the wheel joints a bag is read with (None: infer them from each message).

    Parameters
    ----------
    wheel_names : sequence of str, optional
        ``[right, left]`` given by the caller; wins over the bag's ``custom_data``.
    custom : dict
        The bag's ``custom_data`` (``alqg.wheel_names``: ``right,left``).

    Returns
    -------
    WheelJoints or None
        The joints, or None when neither names them.

    Raises
    ------
    BagFormatError
        If the names are not two different non-empty names.

    """
    if wheel_names is None and WHEEL_NAMES_KEY in custom:
        wheel_names = str(custom[WHEEL_NAMES_KEY]).split(',')
        source = f'custom_data[{WHEEL_NAMES_KEY!r}]'
    else:
        source = 'wheel_names'
    if wheel_names is None:
        return None
    names = [str(name).strip() for name in wheel_names]
    if len(names) != 2:
        raise BagFormatError(f'{source}: expected two joint names [right, left], got {names}')
    try:
        return WheelJoints([names[0]], [names[1]])
    except ValueError as error:
        raise BagFormatError(f'{source}: {error}') from None


def _setpoint(msg, topic: str) -> np.ndarray:
    if len(msg.velocity) != 2:
        raise BagFormatError(f'{topic}: expected 2 velocities, got {len(msg.velocity)}')
    return np.array(list(msg.velocity), dtype=np.float64)


def _applied(msg, topic: str) -> np.ndarray:
    # effort is [u_r, u_l] whatever the plant's joint names (applied_command.py)
    if len(msg.effort) != 2:
        raise BagFormatError(f'{topic}: expected 2 efforts (V), got {len(msg.effort)}')
    return np.array(list(msg.effort), dtype=np.float64)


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


class _Series:
    """Samples of one series in arrival order, kept compact (no message objects)."""

    def __init__(self, width: int) -> None:
        self.width = width
        self.steps = array('q')
        self.values = array('d')

    def add(self, k: int, values: np.ndarray) -> None:
        self.steps.append(k)
        self.values.extend(values)

    def by_step(self) -> Tuple[np.ndarray, np.ndarray, int]:
        """Return sorted unique steps, their first values, and how many repeats were left out."""
        steps = np.frombuffer(self.steps, dtype=np.int64) if len(self.steps) else np.zeros(
            0, np.int64)
        values = np.frombuffer(self.values, dtype=np.float64).reshape(-1, self.width) if len(
            self.values) else np.zeros((0, self.width))
        unique, first = np.unique(steps, return_index=True)
        return unique, values[first], int(steps.size - unique.size)


def _decoders():
    factory = DecoderFactory()
    cache: Dict[int, object] = {}

    def decode(schema, data: bytes):
        decoder = cache.get(schema.id)
        if decoder is None:
            decoder = cache[schema.id] = factory.decoder_for('cdr', schema)
        return decoder(data)

    return decode


def read_run_record(bag: str, namespace: str = '/alqg', dt: Optional[float] = None,
                    name: Optional[str] = None,
                    wheel_names: Optional[Sequence[str]] = None) -> RunRecord:
    """
    Rebuild the run recorded in ``bag``.

    The file is read once, message by message; each message is converted at once into a few
    floats (no message objects are kept), so memory grows with the number of steps times the
    series' widths only. A message that cannot be decoded or has the wrong shape (injected on
    a recorded topic) is left out and counted in ``meta['rejected_messages']``; a second
    message for a step already seen is left out too (the first is kept) and counted in
    ``meta['repeated_samples']``. ``u`` is what the plant applied (``applied_command``);
    bags without that topic (recorded before it existed) pair ``command`` by order with
    ``state_estimate`` as before.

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
    wheel_names : sequence of str, optional
        ``[right, left]`` wheel joint names (default: ``custom_data['alqg.wheel_names']``,
        else inferred; see the module doc).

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
        If a series has gaps (the joint names the bag holds are named when no message had
        the wheels), or ``wheel_names`` is not two different names.

    """
    topics = required_topics(namespace)
    available = bag_topics(bag)
    applied = topics['u'].rsplit('/', 1)[0] + '/' + APPLIED_COMMAND_TOPIC
    if applied in available:
        topics['u'] = applied
    missing = sorted(t for t in topics.values() if t not in available)
    if missing:
        raise MissingTopicsError(f'bag {bag!r} lacks topics needed for a report: '
                                 f'{", ".join(missing)}')
    info = read_metadata(bag) or {}
    custom = info.get('custom_data') or {}
    dt_source = 'argument'
    if dt is None and 'alqg.dt' in custom:
        dt, dt_source = float(custom['alqg.dt']), 'custom_data'
    widths = {'x_true': 4, 'y': 4, 'x_hat': 4, 'r': 2, 'u': 2, 'theta_hat': 3,
              'theta_true': 3}
    series = {key: _Series(width) for key, width in widths.items()}
    stamps: Dict[str, array] = {key: array('q') for key in widths}
    by_topic = {t: key for key, t in topics.items()}
    ordered_u = topics['u'] != applied
    wheels = _WheelReader(wheel_joints_from(wheel_names, custom))
    converters = {'x_true': wheels.state, 'y': wheels.state, 'x_hat': wheels.state,
                  'r': wheels.setpoint,
                  'u': (lambda m, t: _array(m, 2, t)) if ordered_u else _applied,
                  'theta_hat': lambda m, t: _array(m, 3, t),
                  'theta_true': lambda m, t: _array(m, 3, t)}
    unstamped = {'theta_hat', 'theta_true'} | ({'u'} if ordered_u else set())
    counts: Dict[str, int] = dict.fromkeys(topics.values(), 0)
    rejected: Dict[str, int] = {}
    decode = _decoders()
    with open(find_storage_file(bag), 'rb') as stream:
        # a linear read, one chunk at a time: the seeking reader's file-order iteration
        # decompresses every chunk before it yields the first message (the whole bag's
        # messages in memory: 70 MB for a 20 s bag)
        reader = NonSeekingReader(stream)
        for schema, channel, message in reader.iter_messages(
                topics=list(topics.values()), log_time_order=False):
            topic = channel.topic
            key = by_topic[topic]
            counts[topic] += 1
            try:
                msg = decode(schema, message.data)
                values = converters[key](msg, topic)
                stamp = None if key in unstamped else _ns(msg.header.stamp)
            except Exception:  # noqa: B902 - any undecodable or misshaped message is left out
                rejected[topic] = rejected.get(topic, 0) + 1
                continue
            if stamp is None:
                series[key].values.extend(values)
            else:
                stamps[key].append(stamp)
                series[key].add(-1, values)
    hint = ''
    if rejected and wheels.names_seen:
        hint = (f' ({sum(rejected.values())} messages left out; their joint names: '
                f'{[list(n) for n in wheels.names_seen]}; read with wheel_names / alqg report '
                f'--wheel-names RIGHT LEFT)')
    if dt is None:
        try:
            dt = _infer_dt_ns(list(stamps['x_hat']), topics['x_hat']) / NANOSECONDS_PER_SECOND
        except BagFormatError as error:
            raise BagFormatError(f'bag {bag!r}: {error}{hint}') from None
        dt_source = 'stamps'
    for key in widths:
        if key not in unstamped:
            series[key].steps = array('q', (step_from_stamp_ns(s, dt) for s in stamps[key]))
    anchors = {'theta_true': 'x_true', 'theta_hat': 'x_hat', 'u': 'x_hat'}
    for key in unstamped:
        anchor = series[anchors[key]].steps
        count = min(len(anchor), len(series[key].values) // widths[key])
        series[key].steps = array('q', anchor[:count])
        del series[key].values[count * widths[key]:]

    dense, repeated = {}, {}
    for key, samples in series.items():
        dense[key] = samples.by_step()
        if dense[key][2]:
            repeated[topics[key]] = dense[key][2]
    estimate_steps = dense['x_hat'][0]
    mismatch = np.flatnonzero(estimate_steps != np.arange(estimate_steps.size))
    n_steps = int(mismatch[0]) if mismatch.size else int(estimate_steps.size)
    if n_steps == 0:
        raise BagFormatError(f'bag {bag!r}: {topics["x_hat"]} has no message for step 0')
    gaps, arrays = [], {}
    for key, (steps, values, _) in dense.items():
        inside = (steps >= 0) & (steps < n_steps)
        have = np.zeros(n_steps, dtype=bool)
        have[steps[inside]] = True
        if not have.all():
            absent = np.flatnonzero(~have)
            gaps.append(f'{topics[key]} ({key}) lacks {absent.size} of steps 0..{n_steps - 1}, '
                        f'first {absent[:5].tolist()}')
            continue
        out = np.empty((n_steps, widths[key]))
        out[steps[inside]] = values[inside]
        arrays[key] = out
    if gaps:
        raise BagFormatError(f'bag {bag!r} is incomplete: ' + '; '.join(gaps) + hint)
    t = np.array([step_time(k, dt) for k in range(n_steps)])
    bag_dir = bag if os.path.isdir(bag) else os.path.dirname(bag)
    meta = {
        'source': 'bag',
        'bag': os.path.abspath(bag_dir),
        'scenario': name or custom.get('alqg.scenario') or os.path.basename(
            os.path.normpath(bag_dir)),
        'n_steps': n_steps,
        'dt': dt,
        'dt_source': dt_source,
        'message_counts': counts,
        'rejected_messages': rejected,
        'repeated_samples': repeated,
        'command_source': 'applied' if not ordered_u else 'command, paired by order',
        'wheel_joints': list(wheels.joints.names) if wheels.joints else 'inferred',
        'custom_data': dict(custom),
    }
    return RunRecord(dt=dt, t=t, meta=meta, **arrays)


def read_run_records(bags: Sequence[str], namespace: str = '/alqg',
                     wheel_names: Optional[Sequence[str]] = None
                     ) -> Tuple[Dict[str, RunRecord], List[str]]:
    """
    Read several bags; names come from each record's ``meta['scenario']``, made unique.

    Parameters
    ----------
    bags : sequence of str
        Bag directories.
    namespace : str
        Namespace of the topics.
    wheel_names : sequence of str, optional
        ``[right, left]`` wheel joint names for every bag (see :func:`read_run_record`).

    Returns
    -------
    records : dict
        Name -> record, in the order given.
    names : list of str
        The names used.

    """
    records: Dict[str, RunRecord] = {}
    for bag in bags:
        record = read_run_record(bag, namespace=namespace, wheel_names=wheel_names)
        base = str(record.meta['scenario'])
        name, i = base, 2
        while name in records:
            name, i = f'{base}_{i}', i + 1
        records[name] = record
    return records, list(records)
