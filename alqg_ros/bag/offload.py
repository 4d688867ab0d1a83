"""
A :class:`BagWriter` that runs in a helper process, so the recording thread only queues bytes.

Writing one message with :class:`alqg_ros.bag.writer.BagWriter` costs about 8 us of Python
(CDR trim, MCAP record, index, statistics); at ten messages per control step that is a large
share of a 1 kHz lockstep loop when the recorder shares the graph's thread and GIL.
:class:`OffloadedBagWriter` keeps the same interface but only packs each message into a
buffer (about 1 us) that is sent in batches through a pipe to a child process (started with
``spawn``, never ``fork``: the parent has DDS threads) which owns the real ``BagWriter``.

Batches are sent when they exceed ``batch_bytes`` and on :meth:`maybe_flush` (called by the
recorder's timer), so at most one timer period of messages is only in the parent's memory. If
the parent dies (even by SIGKILL) the child sees the pipe close and *finishes* the bag with
everything it received (summary, metadata.yaml). A write error in the child (disk full ...)
comes back through a second pipe and is raised by the next :meth:`write` or :meth:`close` as
:class:`BagWriteError`.
"""

import multiprocessing
import os
import pickle
import signal
import struct
import threading
from typing import Dict, Optional, Sequence

from alqg_ros.bag.errors import BagError, BagFormatError, BagWriteError
from alqg_ros.bag.metadata import QosProfile
from alqg_ros.bag.schemas import MessageDefinitions
from alqg_ros.bag.writer import BagWriter, storage_file_name


_FRAME = struct.Struct('<HqqII')  # channel index, log time, publish time, sequence, length
_MESSAGES, _TOPIC, _FLUSH, _CUSTOM, _CLOSE = b'M', b'T', b'F', b'C', b'X'


def lower_priority(increment: int) -> int:
    """
    Add ``increment`` to the niceness of every thread of this process (Linux: per thread).

    Threads created later inherit their creator's niceness. The recorder executable and the
    writer helper use it; an in-process recorder never changes the graph process' priority.

    Parameters
    ----------
    increment : int
        Niceness to add (0 or less does nothing); the result is capped at 19.

    Returns
    -------
    int
        Number of threads changed.

    """
    if increment <= 0:
        return 0
    try:
        threads = [int(tid) for tid in os.listdir('/proc/self/task')]
    except OSError:
        threads = [0]  # the calling thread
    changed = 0
    for tid in threads:
        try:
            current = os.getpriority(os.PRIO_PROCESS, tid)
            os.setpriority(os.PRIO_PROCESS, tid, min(19, current + increment))
            changed += 1
        except OSError:
            pass  # a thread that just ended
    return changed


def _child(conn, results, output_dir: str, bag_name: str, options: dict,
           nice: int = 0) -> None:
    """Run the real writer until the parent closes (or dies)."""
    # Ctrl-C in a terminal signals the whole process group: the parent decides when the bag
    # ends (it closes the pipe, or dies), so the helper ignores SIGINT and SIGTERM.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    lower_priority(nice)
    writer = None
    topics = []
    try:
        writer = BagWriter(output_dir, bag_name, **options)
        results.send(('ready', None))
        while True:
            try:
                packet = conn.recv_bytes()
            except (EOFError, OSError):
                break  # the parent is gone: finish what we have
            tag, body = packet[:1], memoryview(packet)[1:]
            if tag == _MESSAGES:
                pos, end = 0, len(body)
                while pos < end:
                    index, log_time, publish, sequence, size = _FRAME.unpack_from(body, pos)
                    pos += _FRAME.size
                    if not writer.write(topics[index], bytes(body[pos:pos + size]), log_time,
                                        publish, sequence):
                        topic = topics[index]
                        count = writer.rejected[topic]
                        if count == 1 or count % 1000 == 0:  # a flood must not fill the pipe
                            results.send(('rejected', (topic, count,
                                                       writer.rejection_reasons[topic])))
                    pos += size
            elif tag == _TOPIC:
                topic, type_name, profiles, digest, text = pickle.loads(body)
                writer.add_topic(topic, type_name, profiles, type_hash=digest, definition=text)
                topics.append(topic)
            elif tag == _FLUSH:
                writer.maybe_flush()
            elif tag == _CUSTOM:
                writer.set_custom_data(*pickle.loads(body))
            elif tag == _CLOSE:
                results.send(('closed', writer.close()))
                return
        writer.close()
    except BaseException as error:  # noqa: B902 - every failure must reach the parent
        kind = 'write_error' if isinstance(error, OSError) else 'error'
        if writer is not None and not isinstance(error, OSError):
            # an OSError left its note already (BagWriter._fail); anything else says here
            # what failed, so the half bag is never mistaken for a complete one
            writer.write_failed_note(f'recording {writer.path!r} failed in the writer '
                                     f'process: {type(error).__name__}: {error}')
        try:
            results.send((kind, f'{type(error).__name__}: {error}'))
        except (OSError, EOFError):
            pass


class OffloadedBagWriter:
    """
    Same use as :class:`BagWriter` (``add_topic``, ``write``, ``close`` ...), writing in a child.

    Parameters
    ----------
    output_dir, bag_name : str
        Where the bag goes.
    batch_bytes : int
        Buffered bytes after which a batch is sent to the child.
    start_timeout : float
        Seconds to wait for the child to create the bag.
    nice : int
        Niceness the child adds to its own (0: none); a lower priority lets the writing fill
        the CPU time the publishing processes leave idle.
    **options
        Passed to :class:`BagWriter` in the child (``compression``, ``chunk_size`` ...).

    Raises
    ------
    BagWriteError
        If the child cannot create the bag (the child's message is included).

    """

    def __init__(self, output_dir: str, bag_name: str, batch_bytes: int = 256 * 1024,
                 start_timeout: float = 60.0, nice: int = 0, **options) -> None:
        """Start the child process and wait until it has created the bag."""
        self.bag_dir = os.path.join(output_dir, bag_name)
        self.storage_file = storage_file_name(bag_name)
        self.path = os.path.join(self.bag_dir, self.storage_file)
        self.failed: Optional[str] = None
        self._definitions = options.pop('definitions', None) or MessageDefinitions()
        self._batch_bytes = int(batch_bytes)
        self._buffer = bytearray(_MESSAGES)
        self._index: Dict[str, int] = {}
        self._types: Dict[str, str] = {}
        self._counts: Dict[str, int] = {}
        self._closed = False
        self._info: Optional[dict] = None
        #: Topic -> messages the writer process left out as malformed (as reported so far).
        self.rejected: Dict[str, int] = {}
        #: Topic -> why the first one was refused.
        self.rejection_reasons: Dict[str, str] = {}
        # Callbacks and timers may run on different threads (rclpy's EventsExecutor has a timer
        # thread): every use of the buffer and the pipe holds this lock.
        self._lock = threading.RLock()
        context = multiprocessing.get_context('spawn')
        reader, self._conn = context.Pipe(duplex=False)
        self._results, sender = context.Pipe(duplex=False)
        self._process = context.Process(
            target=_child, args=(reader, sender, output_dir, bag_name, options, int(nice)),
            name=f'bag-writer-{bag_name}', daemon=True)
        self._process.start()
        reader.close()
        sender.close()
        if not self._results.poll(start_timeout):
            self._process.kill()
            raise BagWriteError(f'bag writer process for {self.path!r} did not start')
        kind, detail = self._results.recv()
        if kind != 'ready':
            self._process.join(5)
            raise BagWriteError(f'cannot create bag {self.bag_dir!r}: {detail}')

    @property
    def pid(self) -> Optional[int]:
        """Process id of the writer process."""
        return self._process.pid

    def _check(self) -> None:
        while self.failed is None and self._results.poll():
            kind, detail = self._results.recv()
            if kind in ('write_error', 'error'):
                self.failed = detail
            elif kind == 'rejected':
                topic, count, reason = detail
                self.rejected[topic] = count
                self.rejection_reasons.setdefault(topic, reason)
        if self.failed is not None:
            raise BagWriteError(f'bag {self.path!r} failed in the writer process: {self.failed}')
        if self._closed:
            raise BagError(f'bag {self.path!r} is closed')

    def _send(self, tag: bytes, body: bytes = b'') -> None:
        try:
            self._conn.send_bytes(tag + body)
        except OSError as error:
            self.failed = self.failed or f'writer process gone ({error})'
            self._check()

    def _send_batch(self) -> None:
        if len(self._buffer) > 1:
            data, self._buffer = bytes(self._buffer), bytearray(_MESSAGES)
            self._send(b'', data)

    def add_topic(self, topic: str, type_name: str,
                  offered_qos_profiles: Sequence[QosProfile] = (),
                  type_hash: Optional[str] = None, definition: Optional[str] = None) -> int:
        """
        Register a topic (the schema text and hash are resolved here, so errors are immediate).

        Parameters
        ----------
        topic, type_name : str
            Topic and ``pkg/msg/Type``.
        offered_qos_profiles : sequence of QosProfile
            Offered profiles.
        type_hash, definition : str, optional
            As for :meth:`BagWriter.add_topic`.

        Returns
        -------
        int
            Index of the topic in this writer.

        """
        with self._lock:
            self._check()
            if topic in self._index:
                return self._index[topic]
            text = definition if definition is not None else self._definitions.full_text(type_name)
            digest = type_hash if type_hash is not None else self._definitions.type_hash(type_name)
            self._send_batch()
            self._send(_TOPIC, pickle.dumps((topic, type_name, list(offered_qos_profiles), digest,
                                             text)))
            self._index[topic] = len(self._index)
            self._types[topic] = type_name
            self._counts[topic] = 0
            return self._index[topic]

    @property
    def topics(self):
        """Names of the registered topics."""
        return list(self._index)

    def message_count(self, topic: Optional[str] = None) -> int:
        """
        Return the number of messages handed over (on one topic, or in all).

        Parameters
        ----------
        topic : str, optional
            Topic name.

        Returns
        -------
        int
            The count.

        """
        if topic is not None:
            return self._counts.get(topic, 0)
        return sum(self._counts.values())

    def write(self, topic: str, data: bytes, log_time: int, publish_time: Optional[int] = None,
              sequence: int = 0) -> None:
        """
        Queue one message for the writer process.

        Parameters
        ----------
        topic : str
            A registered topic.
        data : bytes
            CDR bytes.
        log_time, publish_time : int
            Times in ns (``publish_time`` defaults to ``log_time``).
        sequence : int
            Publisher sequence number.

        Raises
        ------
        BagWriteError
            If the writer process reported an error.

        """
        with self._lock:
            if self.failed is not None or self._closed:
                self._check()
            index = self._index.get(topic)
            if index is None:
                raise BagFormatError(f'topic {topic!r} is not registered; call add_topic first')
            buffer = self._buffer
            publish = log_time if publish_time is None else publish_time
            buffer += _FRAME.pack(index, log_time, publish, sequence & 0xFFFFFFFF, len(data))
            buffer += data
            self._counts[topic] += 1
            if len(buffer) >= self._batch_bytes:
                self._send_batch()
                self._check()

    def maybe_flush(self) -> bool:
        """
        Send the buffered messages and let the child close a chunk that is open too long.

        Returns
        -------
        bool
            Always True (the child decides about the chunk).

        """
        with self._lock:
            self._check()
            self._send_batch()
            self._send(_FLUSH)
            return True

    def flush(self) -> None:
        """Send the buffered messages to the child."""
        self.maybe_flush()

    def set_custom_data(self, key: str, value: str) -> None:
        """
        Set one ``custom_data`` entry of metadata.yaml.

        Parameters
        ----------
        key, value : str
            Entry.

        """
        with self._lock:
            self._check()
            self._send(_CUSTOM, pickle.dumps((key, value)))

    def close(self, timeout: float = 120.0) -> dict:
        """
        Send what is buffered, let the child finish the bag, and wait for it.

        Parameters
        ----------
        timeout : float
            Seconds to wait for the child.

        Returns
        -------
        dict
            The ``rosbag2_bagfile_information`` mapping written.

        Raises
        ------
        BagWriteError
            If the child reported an error or did not finish in time.

        """
        with self._lock:
            if self._closed:
                return self._info
            self._check()
            self._send_batch()
            self._send(_CLOSE)
            self._closed = True
            kind, detail = 'rejected', None
            while kind == 'rejected':
                if not self._results.poll(timeout):
                    self._process.kill()
                    raise BagWriteError(f'bag writer process for {self.path!r} did not finish')
                kind, detail = self._results.recv()
                if kind == 'rejected':
                    topic, count, reason = detail
                    self.rejected[topic] = count
                    self.rejection_reasons.setdefault(topic, reason)
            self._process.join(10)
            self._conn.close()
            if kind != 'closed':
                self.failed = detail
                raise BagWriteError(f'bag {self.path!r} failed in the writer process: {detail}')
            self._info = detail
            return detail

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` has finished the bag."""
        return self._closed
