"""
Recover a bag whose recorder was killed (SIGKILL, power loss) before it finished the file.

A killed recorder leaves ``<name>_0.mcap`` without its last chunk, summary and footer, and no
``metadata.yaml``. Every chunk written before the kill is complete (the writer hands each one
to the OS as soon as it is closed), so a sequential read gets all of them; :func:`recover`
copies those messages into a new, complete file with the same schemas, channels, QoS metadata
and times, keeps the damaged original as ``<name>_0.mcap.truncated`` and writes
``metadata.yaml``.
"""

import glob
import os
from typing import Dict

from alqg_ros.bag.errors import BagFormatError
from alqg_ros.bag.metadata import QosProfile
from alqg_ros.bag.writer import BagWriter, storage_file_name
from mcap.stream_reader import StreamReader


def find_storage_file(bag: str) -> str:
    """
    Return the MCAP file of a bag directory (or ``bag`` itself if it is a file).

    Parameters
    ----------
    bag : str
        Bag directory or ``.mcap`` path.

    Returns
    -------
    str
        Path of the storage file.

    Raises
    ------
    BagFormatError
        If there is no single ``.mcap`` file.

    """
    if os.path.isfile(bag):
        return bag
    files = sorted(glob.glob(os.path.join(bag, '*.mcap')))
    if len(files) != 1:
        raise BagFormatError(f'expected exactly one .mcap file in {bag!r}, found {files}')
    return files[0]


def _parse_qos(text: str):
    if not text:
        return []
    import yaml
    return [QosProfile.from_dict(item) for item in (yaml.safe_load(text) or [])]


def recover(bag: str) -> Dict[str, object]:
    """
    Rewrite a truncated bag so that every complete chunk in it is readable with an index.

    Parameters
    ----------
    bag : str
        Bag directory (or its ``.mcap`` file).

    Returns
    -------
    dict
        ``messages`` (recovered count), ``topics`` (topic -> count), ``path`` (new file),
        ``truncated`` (where the original was kept), ``error`` (why reading stopped, or
        ``None`` if the file was complete).

    Raises
    ------
    BagFormatError
        If the file does not start with an MCAP header.

    """
    # absolute at once: BagWriter below builds its path from the directory, and a relative
    # path would differ from it after the original was moved aside (issue 13, point 2)
    path = os.path.abspath(find_storage_file(bag))
    bag_dir = os.path.dirname(path)
    name = os.path.basename(path)[:-len('_0.mcap')] if path.endswith('_0.mcap') else (
        os.path.splitext(os.path.basename(path))[0])
    schemas, channels, messages = {}, {}, []
    stop_reason = None
    header_seen = False
    with open(path, 'rb') as stream:
        reader = StreamReader(stream, record_size_limit=1 << 31)
        try:
            for record in reader.records:
                kind = type(record).__name__
                if kind == 'Header':
                    header_seen = True
                elif kind == 'Schema':
                    schemas[record.id] = record
                elif kind == 'Channel':
                    channels[record.id] = record
                elif kind == 'Message':
                    messages.append(record)
                elif kind == 'Footer':
                    break
        except Exception as error:  # noqa: B902 - any decoding error marks the truncation point
            stop_reason = f'{type(error).__name__}: {error}'
    if not header_seen:
        raise BagFormatError(f'{path!r} does not start with an MCAP header ({stop_reason})')
    if path != os.path.join(bag_dir, storage_file_name(os.path.basename(bag_dir))):
        # checked before anything is moved, so a refused recovery leaves the bag as it was
        raise BagFormatError(f'{path!r} is not named <bag>_0.mcap inside its bag directory')
    truncated = path + '.truncated'
    os.replace(path, truncated)
    metadata_path = os.path.join(bag_dir, 'metadata.yaml')
    if os.path.exists(metadata_path):
        os.replace(metadata_path, metadata_path + '.before-recover')
    for note in ('FAILED', '.FAILED.reserved'):
        if os.path.exists(os.path.join(bag_dir, note)):
            os.remove(os.path.join(bag_dir, note))
    writer = BagWriter(os.path.dirname(bag_dir), os.path.basename(bag_dir), trim_padding=False,
                       flush_interval=0)
    if writer.path != path:
        writer._file.close()
        os.remove(writer.path)
        raise BagFormatError(f'{path!r} is not named <bag>_0.mcap inside its bag directory')
    for channel in channels.values():
        schema = schemas.get(channel.schema_id)
        if schema is None:
            continue
        writer.add_topic(channel.topic, schema.name,
                         _parse_qos(channel.metadata.get('offered_qos_profiles', '')),
                         type_hash=channel.metadata.get('topic_type_hash', ''),
                         definition=schema.data.decode('utf-8'))
    counts: Dict[str, int] = {}
    for message in messages:
        channel = channels.get(message.channel_id)
        if channel is None or channel.schema_id not in schemas:
            continue
        writer.write(channel.topic, message.data, message.log_time, message.publish_time,
                     message.sequence)
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
    writer.set_custom_data('alqg_ros.recovered_from', os.path.basename(truncated))
    writer.close()
    return {'messages': sum(counts.values()), 'topics': counts, 'path': path,
            'truncated': truncated, 'error': stop_reason, 'name': name}
