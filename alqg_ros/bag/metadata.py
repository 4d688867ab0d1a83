"""
rosbag2 Jazzy bag metadata (``metadata.yaml``, version 9) and QoS profile serialization.

The field set and order follow ``rosbag2_storage``'s ``convert<BagMetadata>::encode`` on Jazzy:
``version, storage_identifier, duration, starting_time, message_count,
topics_with_message_count, compression_format, compression_mode, relative_file_paths, files,
custom_data, ros_distro``. In version 9 ``offered_qos_profiles`` is a YAML sequence inside
``metadata.yaml`` with policies as strings (``keep_last``, ``reliable`` ...), while the MCAP
channel metadata holds the same sequence dumped to a YAML *string*. The text is emitted in
yaml-cpp's block style (``custom_data: ~``, empty strings as ``""``) so that the files look like
the ones ``ros2 bag record`` writes; any YAML parser reads them.
"""

from dataclasses import dataclass
import os
from typing import Dict, List, Optional, Sequence


#: The metadata version rosbag2 writes on Jazzy.
ROSBAG2_VERSION = 9
#: rmw's "infinite" duration, as rosbag2 writes it.
DURATION_INFINITE_NS = 0x7FFFFFFFFFFFFFFF
_NS = 1_000_000_000

_HISTORY = ('system_default', 'keep_last', 'keep_all', 'unknown')
_RELIABILITY = ('system_default', 'reliable', 'best_effort', 'unknown', 'best_available')
_DURABILITY = ('system_default', 'transient_local', 'volatile', 'unknown', 'best_available')
_LIVELINESS = ('system_default', 'automatic', 'manual_by_node', 'manual_by_topic', 'unknown',
               'best_available')


@dataclass(frozen=True)
class QosProfile:
    """
    An offered QoS profile as rosbag2 records it (policies as rmw's lower-case names).

    Attributes
    ----------
    history, reliability, durability, liveliness : str
        Policy names, e.g. ``keep_last``, ``reliable``, ``volatile``, ``automatic``.
    depth : int
        History depth.
    deadline_ns, lifespan_ns, liveliness_lease_duration_ns : int
        Durations in nanoseconds (:data:`DURATION_INFINITE_NS` for infinite).
    avoid_ros_namespace_conventions : bool
        rmw flag.

    """

    history: str = 'keep_last'
    depth: int = 10
    reliability: str = 'reliable'
    durability: str = 'volatile'
    deadline_ns: int = DURATION_INFINITE_NS
    lifespan_ns: int = DURATION_INFINITE_NS
    liveliness: str = 'automatic'
    liveliness_lease_duration_ns: int = DURATION_INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def to_dict(self) -> Dict[str, object]:
        """
        Return the profile in rosbag2's version-9 mapping (key order as rosbag2 writes it).

        Returns
        -------
        dict
            ``history, depth, reliability, durability, deadline, lifespan, liveliness,
            liveliness_lease_duration, avoid_ros_namespace_conventions``.

        """
        return {
            'history': self.history,
            'depth': int(self.depth),
            'reliability': self.reliability,
            'durability': self.durability,
            'deadline': _time(self.deadline_ns),
            'lifespan': _time(self.lifespan_ns),
            'liveliness': self.liveliness,
            'liveliness_lease_duration': _time(self.liveliness_lease_duration_ns),
            'avoid_ros_namespace_conventions': bool(self.avoid_ros_namespace_conventions),
        }

    @classmethod
    def from_dict(cls, data: Dict[str, object]) -> 'QosProfile':
        """
        Build a profile from a version-9 (names) or older (integer enums) mapping.

        Parameters
        ----------
        data : dict
            One entry of ``offered_qos_profiles``.

        Returns
        -------
        QosProfile
            The profile.

        """
        def name(value, table):
            if isinstance(value, int) and 0 <= value < len(table):
                return table[value]
            return str(value)

        def ns(value):
            return int(value['sec']) * _NS + int(value['nsec'])

        return cls(
            history=name(data['history'], _HISTORY), depth=int(data['depth']),
            reliability=name(data['reliability'], _RELIABILITY),
            durability=name(data['durability'], _DURABILITY),
            deadline_ns=ns(data['deadline']), lifespan_ns=ns(data['lifespan']),
            liveliness=name(data['liveliness'], _LIVELINESS),
            liveliness_lease_duration_ns=ns(data['liveliness_lease_duration']),
            avoid_ros_namespace_conventions=bool(data['avoid_ros_namespace_conventions']))


def _time(ns: int) -> Dict[str, int]:
    ns = int(ns)
    return {'sec': ns // _NS, 'nsec': ns % _NS}


def _scalar(value: object) -> str:
    if value is None:
        return '~'
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    text = str(value)
    plain = (text and text.strip() == text and not text[0] in '!&*-?[]{}|>\'"%@`#,'
             and ': ' not in text and ' #' not in text and '\n' not in text
             and text.lower() not in ('~', 'null', 'true', 'false', 'yes', 'no', 'on', 'off')
             and not _looks_numeric(text))
    if plain:
        return text
    return '"' + text.replace('\\', '\\\\').replace('"', '\\"').replace('\n', '\\n') + '"'


def _looks_numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def dump_yaml(value: object, indent: int = 0) -> str:
    """
    Emit ``value`` (dicts, lists, scalars) as block YAML in yaml-cpp's style.

    Parameters
    ----------
    value : object
        Nested dicts (insertion order kept), lists and scalars.
    indent : int
        Indentation of the top level.

    Returns
    -------
    str
        The YAML text, one trailing newline.

    """
    return '\n'.join(_lines(value, indent)) + '\n'


def _lines(value: object, indent: int) -> List[str]:
    pad = ' ' * indent
    out = []
    if isinstance(value, dict):
        if not value:
            return [pad + '{}']
        for key, item in value.items():
            if isinstance(item, dict) and item:
                out.append(f'{pad}{key}:')
                out.extend(_lines(item, indent + 2))
            elif isinstance(item, list) and item:
                out.append(f'{pad}{key}:')
                out.extend(_lines(item, indent + 2))
            elif isinstance(item, (dict, list)):
                out.append(f'{pad}{key}: ' + ('{}' if isinstance(item, dict) else '[]'))
            else:
                out.append(f'{pad}{key}: {_scalar(item)}')
        return out
    if isinstance(value, list):
        if not value:
            return [pad + '[]']
        for item in value:
            if isinstance(item, (dict, list)) and item:
                inner = _lines(item, indent + 2)
                out.append(pad + '- ' + inner[0][indent + 2:])
                out.extend(inner[1:])
            else:
                out.append(pad + '- ' + _scalar(item))
        return out
    return [pad + _scalar(value)]


def serialize_qos_profiles(profiles: Sequence[QosProfile]) -> str:
    """
    Return the ``offered_qos_profiles`` string of an MCAP channel, as rosbag2 writes it.

    Parameters
    ----------
    profiles : sequence of QosProfile
        The publishers' offered profiles.

    Returns
    -------
    str
        YAML sequence text (no trailing newline, like ``YAML::Dump``); ``''`` if empty.

    """
    if not profiles:
        return ''
    return dump_yaml([p.to_dict() for p in profiles]).rstrip('\n')


@dataclass
class TopicInfo:
    """
    A recorded topic: what metadata.yaml says about it.

    Attributes
    ----------
    name, type : str
        Topic name and ``pkg/msg/Type``.
    offered_qos_profiles : list of QosProfile
        Publishers' offered QoS when the topic was discovered.
    type_description_hash : str
        ``RIHS01_...`` hash.
    message_count : int
        Messages written.
    serialization_format : str
        Always ``cdr``.

    """

    name: str
    type: str  # noqa: A003 - rosbag2's field name
    offered_qos_profiles: List[QosProfile]
    type_description_hash: str
    message_count: int = 0
    serialization_format: str = 'cdr'


#: ``ros_distro`` of a bag when ``ROS_DISTRO`` is not set: the distribution of the pinned wheels.
DEFAULT_ROS_DISTRO = 'jazzy'


def current_ros_distro() -> str:
    """
    Return the ROS distribution a bag records: ``ROS_DISTRO``, else :data:`DEFAULT_ROS_DISTRO`.

    rosbag2 writes the ``ROS_DISTRO`` of the recording process. The PyPI wheels set no
    environment, so without it the distribution of the pinned wheels (Jazzy) is written.

    Returns
    -------
    str
        The distribution name.

    """
    return os.environ.get('ROS_DISTRO', '').strip() or DEFAULT_ROS_DISTRO


def bag_metadata(topics: Sequence[TopicInfo], relative_file: str, starting_time_ns: int,
                 duration_ns: int, compression_format: str = '', compression_mode: str = '',
                 custom_data: Optional[Dict[str, str]] = None,
                 ros_distro: Optional[str] = None) -> Dict[str, object]:
    """
    Return the ``rosbag2_bagfile_information`` mapping of a single-file bag.

    Parameters
    ----------
    topics : sequence of TopicInfo
        Recorded topics with their counts.
    relative_file : str
        File name of the storage file (``<name>_0.mcap``).
    starting_time_ns, duration_ns : int
        Earliest log time and span of log times.
    compression_format, compression_mode : str
        rosbag2's *file/message* compression; MCAP chunk compression is internal to the
        storage, and rosbag2 records ``''`` for both in that case.
    custom_data : dict of str, optional
        Free key/value pairs (``~`` when empty, as rosbag2 writes it).
    ros_distro : str, optional
        Distribution name (default: :func:`ros_distro`, i.e. ``ROS_DISTRO``).

    Returns
    -------
    dict
        The inner mapping (wrap it as ``{'rosbag2_bagfile_information': ...}`` for the file).

    """
    count = sum(t.message_count for t in topics)
    return {
        'version': ROSBAG2_VERSION,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': int(duration_ns)},
        'starting_time': {'nanoseconds_since_epoch': int(starting_time_ns)},
        'message_count': count,
        'topics_with_message_count': [
            {
                'topic_metadata': {
                    'name': t.name,
                    'type': t.type,
                    'serialization_format': t.serialization_format,
                    'offered_qos_profiles': [p.to_dict() for p in t.offered_qos_profiles],
                    'type_description_hash': t.type_description_hash,
                },
                'message_count': t.message_count,
            }
            for t in topics
        ],
        'compression_format': compression_format,
        'compression_mode': compression_mode,
        'relative_file_paths': [relative_file],
        'files': [{
            'path': relative_file,
            'starting_time': {'nanoseconds_since_epoch': int(starting_time_ns)},
            'duration': {'nanoseconds': int(duration_ns)},
            'message_count': count,
        }],
        'custom_data': dict(custom_data) if custom_data else None,
        'ros_distro': ros_distro if ros_distro is not None else current_ros_distro(),
    }


def metadata_yaml(info: Dict[str, object]) -> str:
    """
    Return the text of ``metadata.yaml`` for a ``rosbag2_bagfile_information`` mapping.

    Parameters
    ----------
    info : dict
        Result of :func:`bag_metadata`.

    Returns
    -------
    str
        YAML text.

    """
    return dump_yaml({'rosbag2_bagfile_information': info})
