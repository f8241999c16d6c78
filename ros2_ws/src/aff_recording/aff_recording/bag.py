"""
rosbag2-compatible MCAP bags: a writer for the recorder and readers for tests and tools.

A bag is a directory, as ``ros2 bag record`` makes it::

    <bag_dir>/<name>_0.mcap    MCAP, profile 'ros2', 'ros2msg' schemas, 'cdr' messages
    <bag_dir>/metadata.yaml     rosbag2 (Jazzy) metadata, version 9

so that ``ros2 bag info/play``, Foxglove, PlotJuggler, ``rosbags`` and ``mcap_ros2`` read it.
Schemas carry the complete definition (the top type's ``.msg`` text, then for each nested
type a line of 80 ``=``, ``MSG: pkg/Type`` and its text), built as rosbag2 builds it from the
``.msg`` files installed under ``<prefix>/share/<pkg>/msg/``.

This module does not import rclpy at module level: the writer works on CDR bytes, and only
:func:`read_messages` (deserialisation) imports ``rclpy.serialization`` when called.
Times are nanoseconds; in this project they are simulation time.
"""

import contextlib
import dataclasses
import errno
import heapq
import importlib
import importlib.metadata
import json
import logging
import os
from pathlib import Path
import re
import struct
import sys

from mcap.data_stream import ReadDataStream, RecordBuilder
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import (Channel, Chunk, ChunkIndex, DataEnd, Footer, Message, Metadata,
                          MetadataIndex, Schema, Statistics, SummaryOffset)
from mcap.stream_reader import breakup_chunk, StreamReader
from mcap.writer import CompressionType, MCAP0_MAGIC, Writer
import yaml
import zstandard

_LOG = logging.getLogger(__name__)

METADATA_FILE = 'metadata.yaml'
METADATA_VERSION = 9
ROS_DISTRO = 'jazzy'
SEPARATOR = '=' * 80
_PRIMITIVES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'))
_CONSTANT_RE = re.compile(r'^\S+\s+[A-Za-z0-9_]+\s*=')
_TYPE_RE = re.compile(r'^([A-Za-z0-9_]+)/(?:msg/)?([A-Za-z0-9_]+)$')
# rmw's RMW_DURATION_INFINITE, as rosbag2 writes it: {sec: 9223372036, nsec: 854775807}.
_INFINITE_NS = 2**63 - 1

DISK_FULL_ERRNOS = (errno.ENOSPC, errno.EDQUOT)
"""The errors of a full disk: no space left on the device, or the user's quota used up."""
DISK_FULL_EXIT = 3
"""Exit code of a process stopped by a full disk (the recorder, ``aff-sitl run``, a campaign)."""
RESERVE_FILE = '.disk_reserve'
RESERVE_BYTES = 64 * 1024
"""Space a writer holds from the start, freed to finish the bag when the disk is full."""


class DiskFull(OSError):
    """
    The disk (or the quota) is full: ENOSPC or EDQUOT while writing ``filename``.

    ``str()`` is one line naming the path and the error, e.g. ``disk full: No space left on
    device (ENOSPC) writing runs/x/x_0.mcap``.

    """

    def __init__(self, code, filename):
        super().__init__(code, os.strerror(code), str(filename))

    def __reduce__(self):  # OSError's would pass (errno, strerror, filename)
        return type(self), (self.errno, self.filename)

    def __str__(self):
        return (f'disk full: {self.strerror} ({errno.errorcode.get(self.errno, self.errno)}) '
                f'writing {self.filename}')

    @classmethod
    def from_error(cls, exc, filename=None):
        """Return a DiskFull for an OSError of a full disk, else None."""
        if isinstance(exc, DiskFull):
            return exc
        if isinstance(exc, OSError) and exc.errno in DISK_FULL_ERRNOS:
            return cls(exc.errno, exc.filename or filename or '?')
        return None


# --------------------------------------------------------------------------------------------
# Message definitions

def normalize_type(type_name):
    """
    Return ``type_name`` as ``pkg/msg/Type``.

    Accepts ``pkg/msg/Type`` and ``pkg/Type``; raises ValueError otherwise.

    """
    match = _TYPE_RE.match(type_name)
    if not match:
        raise ValueError(f'message type {type_name!r}: expected pkg/msg/Type')
    return f'{match.group(1)}/msg/{match.group(2)}'


def _share_dirs():
    """Yield the share directories where ``<pkg>/msg/*.msg`` may be installed."""
    seen = set()
    prefixes = os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) + [sys.prefix]
    for prefix in prefixes:
        if prefix and prefix not in seen:
            seen.add(prefix)
            yield Path(prefix) / 'share'


def _interface_file(type_name, suffix):
    pkg, _, name = normalize_type(type_name).split('/')
    for share in _share_dirs():
        path = share / pkg / 'msg' / (name + suffix)
        if path.is_file():
            return path
    return None


def _msg_dependencies(text, package):
    """Return the sorted non-primitive field types of a ``.msg`` text, as written (pkg/Type)."""
    deps = set()
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        base = re.sub(r'\[[^\]]*\]$', '', line.split()[0]).split('<=')[0]
        if base in _PRIMITIVES:
            continue
        deps.add(base if '/' in base else f'{package}/{base}')
    return sorted(deps)


def message_definition(type_name):
    """
    Return the complete ``ros2msg`` definition of ``type_name`` in the rosbag2 layout.

    The text of the type's installed ``.msg`` file, then, depth first and once each, every
    nested type as ``'=' * 80``, ``MSG: pkg/Type`` and its text (rosbag2's
    LocalMessageDefinitionSource does the same). If a ``.msg`` file is not installed, falls
    back to ``rosbags``' Jazzy type store.

    """
    seen = set()

    def expand(name):
        path = _interface_file(name, '.msg')
        if path is None:
            return None
        text = path.read_text(encoding='utf-8')
        for dep in _msg_dependencies(text, normalize_type(name).split('/')[0]):
            key = normalize_type(dep)
            if key in seen:
                continue
            seen.add(key)
            sub = expand(dep)
            if sub is None:
                raise LookupError(dep)
            text += f'\n{SEPARATOR}\nMSG: {dep}\n{sub}'
        return text

    try:
        text = expand(type_name)
    except LookupError:
        text = None
    if text is None:
        from rosbags.typesys import get_typestore, Stores
        text, _ = get_typestore(Stores.ROS2_JAZZY).generate_msgdef(
            normalize_type(type_name), ros_version=2)
    return text


def type_description_hash(type_name):
    """Return the RIHS01 type hash of ``type_name`` from its installed ``.json``, or ''."""
    path = _interface_file(type_name, '.json')
    if path is None:
        return ''
    wanted = normalize_type(type_name)
    for entry in json.loads(path.read_text(encoding='utf-8')).get('type_hashes', []):
        if entry.get('type_name') == wanted:
            return entry.get('hash_string', '')
    return ''


def first_field_type(type_name):
    """
    Return the type of the first field of ``type_name`` as ``pkg/msg/Type`` (or a primitive).

    Read from the installed ``.msg`` file; None if there is none or it has no field.

    """
    path = _interface_file(type_name, '.msg')
    if path is None:
        return None
    package = normalize_type(type_name).split('/')[0]
    for line in path.read_text(encoding='utf-8').splitlines():
        line = line.split('#', 1)[0].strip()
        if not line or _CONSTANT_RE.match(line):
            continue  # blank, comment or constant
        base = line.split()[0]
        if base in _PRIMITIVES or base.rstrip(']').split('[')[0] in _PRIMITIVES:
            return base
        return normalize_type(base if '/' in base else f'{package}/{base}')
    return None


def cdr_leading_stamp_ns(data):
    """
    Return the ``builtin_interfaces/Time`` at the start of a CDR message [ns], or None.

    For messages whose first field is a Time or a ``std_msgs/Header`` (whose first field is
    its stamp): after the 4-byte encapsulation header come int32 ``sec`` and uint32
    ``nanosec``, little or big endian as the encapsulation says.

    """
    if len(data) < 12 or data[0] != 0 or data[1] not in (0, 1):
        return None
    order = 'little' if data[1] == 1 else 'big'
    sec = int.from_bytes(data[4:8], order, signed=True)
    nanosec = int.from_bytes(data[8:12], order, signed=False)
    return sec * 1_000_000_000 + nanosec


def get_message_class(type_name):
    """Return the Python message class of ``pkg/msg/Type`` (imports ``pkg.msg``)."""
    pkg, sub, name = normalize_type(type_name).split('/')
    return getattr(importlib.import_module(f'{pkg}.{sub}'), name)


# --------------------------------------------------------------------------------------------
# QoS as rosbag2 (metadata version 9) writes it

def _duration_dict(duration):
    ns = duration if isinstance(duration, int) else int(duration.nanoseconds)
    ns = min(max(ns, 0), _INFINITE_NS)
    return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}


def qos_profile_dict(profile):
    """
    Return an rclpy ``QoSProfile`` as the rosbag2 v9 mapping (policy names in lower case).

    Duck-typed, so that this module needs no rclpy import.

    """
    def policy(value):
        return value.name.lower() if hasattr(value, 'name') else str(value).lower()

    return {
        'history': policy(profile.history),
        'depth': int(profile.depth),
        'reliability': policy(profile.reliability),
        'durability': policy(profile.durability),
        'deadline': _duration_dict(profile.deadline),
        'lifespan': _duration_dict(profile.lifespan),
        'liveliness': policy(profile.liveliness),
        'liveliness_lease_duration': _duration_dict(profile.liveliness_lease_duration),
        'avoid_ros_namespace_conventions': bool(profile.avoid_ros_namespace_conventions),
    }


def qos_profiles_yaml(profiles):
    """Return the offered QoS profiles as the YAML string rosbag2 stores per MCAP channel."""
    dicts = [p if isinstance(p, dict) else qos_profile_dict(p) for p in profiles]
    return yaml.safe_dump(dicts, sort_keys=False) if dicts else ''


# --------------------------------------------------------------------------------------------
# Writer

@dataclasses.dataclass
class _Topic:
    name: str
    type_name: str
    channel_id: int
    qos_yaml: str
    type_hash: str
    count: int = 0
    sequence: int = 0


class BagWriter:
    """
    Write a rosbag2-compatible bag directory (MCAP storage) from CDR-serialised messages.

    Parameters
    ----------
    bag_dir : str or Path
        The bag directory; created if missing. It may already hold other files (a run
        directory with params/, logs/), but not a ``metadata.yaml`` or ``.mcap``.
        The MCAP file is ``<bag_dir>/<basename>_0.mcap``.
    metadata : dict of str to dict of str to str, optional
        MCAP metadata records written at once (e.g. ``{'config': {...}, 'run': {...}}``).
    chunk_size : int
        Uncompressed chunk size [bytes]. A crash loses at most the chunk being filled: every
        finished chunk is flushed to the file at once, and :meth:`flush` ends a chunk early.
    compression : {'zstd', 'lz4', 'none'}
        Chunk compression.
    reserve_bytes : int
        Space held from the start in ``<bag_dir>/.disk_reserve`` [bytes] and freed to finish
        the bag (or when the disk fills). 0: none.

    A full disk (ENOSPC, EDQUOT) raises :class:`DiskFull` from the call that hit it. The
    writer then takes nothing more; :meth:`close` cuts the MCAP back to its last complete
    chunk, ends it with a summary that indexes what it keeps (so that every reader opens it
    as a finished MCAP) and writes metadata.yaml with those counts (:attr:`kept`).

    """

    def __init__(self, bag_dir, metadata=None, *, chunk_size=1024 * 1024, compression='zstd',
                 reserve_bytes=RESERVE_BYTES):
        self.bag_dir = Path(bag_dir)
        # A run directory also holds params/, logs/, summary.json: refuse only an existing bag.
        if self.bag_dir.exists() and (not self.bag_dir.is_dir() or any(
                p.name == METADATA_FILE or p.suffix == '.mcap' for p in self.bag_dir.iterdir())):
            raise FileExistsError(f'{str(self.bag_dir)!r} already holds a bag')
        modes = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                 'none': CompressionType.NONE}
        if compression not in modes:
            raise ValueError(f'compression {compression!r}: allowed {", ".join(modes)}')
        self.bag_dir.mkdir(parents=True, exist_ok=True)
        self.mcap_path = self.bag_dir / f'{self.bag_dir.resolve().name}_0.mcap'
        self.failed = None   # the DiskFull that stopped the writer
        self.kept = None     # after a full disk: bag_info() of what the file keeps
        self._raised = False
        self._schemas = {}
        self._topics = {}
        self._records = []  # the Schema and Channel records, for a summary after a full disk
        self._start_ns = None
        self._end_ns = None
        self._count = 0
        self._closed = False
        self._chunk_size, self._pending_bytes = chunk_size, 0
        self._reserve = self.bag_dir / RESERVE_FILE if reserve_bytes else None
        with self._disk_guard(self._reserve):
            if self._reserve is not None:
                hold_space(self._reserve, reserve_bytes)
        try:
            with self._disk_guard():
                self._file = _RecordFile(self.mcap_path)
                # The writer's own chunking is off: this class ends each chunk (flush), so it
                # knows which messages the file holds when a write fails.
                self._writer = Writer(self._file, chunk_size=2**62,
                                      compression=modes[compression])
                self._writer.start(profile='ros2', library=_library_identifier())
            self._committed = self._snapshot()
            for name, data in (metadata or {}).items():
                self.add_metadata(name, data)
        except DiskFull:
            self._release_reserve()  # nothing recorded: give the space back
            if hasattr(self, '_file'):
                self._file.close()
            raise

    @property
    def message_count(self):
        """Number of messages written so far."""
        return self._count

    @property
    def closed(self):
        """True once :meth:`close` has run."""
        return self._closed

    def topics(self):
        """Return ``{topic: type_name}`` of the topics added so far."""
        return {t.name: t.type_name for t in self._topics.values()}

    def add_topic(self, name, type_name, qos_yaml=''):
        """
        Register a topic (MCAP channel with its schema); return its channel id.

        ``qos_yaml`` is the offered QoS profiles as rosbag2 stores them (see
        :func:`qos_profiles_yaml`); empty if unknown. Adding the same topic again with the same
        type returns the existing id.

        """
        self._check_open()
        type_name = normalize_type(type_name)
        if name in self._topics:
            topic = self._topics[name]
            if topic.type_name != type_name:
                raise ValueError(
                    f'topic {name!r} already added with type {topic.type_name}, not {type_name}')
            return topic.channel_id
        if type_name not in self._schemas:
            text = message_definition(type_name).encode('utf-8')
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding='ros2msg', data=text)
            self._records.append(Schema(id=self._schemas[type_name], data=text,
                                        encoding='ros2msg', name=type_name))
        type_hash = type_description_hash(type_name)
        metadata = {'offered_qos_profiles': qos_yaml, 'topic_type_hash': type_hash}
        channel_id = self._writer.register_channel(
            topic=name, message_encoding='cdr', schema_id=self._schemas[type_name],
            metadata=metadata)
        self._records.append(Channel(id=channel_id, topic=name, message_encoding='cdr',
                                     metadata=metadata, schema_id=self._schemas[type_name]))
        self._topics[name] = _Topic(name, type_name, channel_id, qos_yaml, type_hash)
        return channel_id

    def write(self, topic, data, log_time_ns, publish_time_ns=None):
        """
        Write one CDR-serialised message of an added topic.

        ``log_time_ns`` is rosbag2's receive time (``ros2 bag play`` orders by it),
        ``publish_time_ns`` its send time (defaults to ``log_time_ns``) [ns].

        """
        self._check_open()
        entry = self._topics.get(topic)
        if entry is None:
            raise KeyError(f'topic {topic!r} was not added to the bag')
        log_time_ns = int(log_time_ns)
        publish_time_ns = log_time_ns if publish_time_ns is None else int(publish_time_ns)
        data = bytes(data)
        self._writer.add_message(entry.channel_id, log_time=log_time_ns, data=data,
                                 publish_time=publish_time_ns, sequence=entry.sequence)
        entry.sequence += 1
        entry.count += 1
        self._count += 1
        self._start_ns = log_time_ns if self._start_ns is None else min(self._start_ns,
                                                                        log_time_ns)
        self._end_ns = log_time_ns if self._end_ns is None else max(self._end_ns, log_time_ns)
        self._pending_bytes += len(data) + _MESSAGE_OVERHEAD
        if self._pending_bytes > self._chunk_size:
            self.flush()

    def add_metadata(self, name, data):
        """Write an MCAP Metadata record ``name`` holding a str-to-str mapping."""
        self._check_open()
        if not isinstance(data, dict) or not all(
                isinstance(k, str) and isinstance(v, str) for k, v in data.items()):
            raise TypeError(f'metadata {name!r}: expected a dict of str to str')
        with self._disk_guard():
            self._writer.add_metadata(name, data)
        self._committed['size'] = self._file.size  # a whole record, outside the open chunk

    def flush(self):
        """End the current chunk and flush the file (bounds what a crash can lose)."""
        self._check_open()
        with self._disk_guard():
            self._writer.flush()
        self._pending_bytes = 0
        self._committed = self._snapshot()

    def close(self):
        """
        Finish the MCAP (summary, indexes, rosbag2 metadata record), write metadata.yaml.

        After a full disk, keep what the file holds instead (see the class); raises
        :class:`DiskFull` if the disk filled here and no earlier call said so.

        """
        if self._closed:
            return
        if self.failed is None:
            try:
                self.flush()  # the last chunk: from here on only the summary can be lost
                self._release_reserve()
                info = self.bag_info()
                with self._disk_guard():
                    # ros2 bag (Jazzy) reads its metadata from this record when present.
                    self._writer.add_metadata('rosbag2', {'serialized_metadata': yaml.safe_dump(
                        info, sort_keys=False)})
                    self._writer.finish()
                    self._file.close()
                    _write_metadata_yaml(self.bag_dir, info)
            except DiskFull:
                self._raised = False  # raised in here: the caller has not heard of it yet
        self._closed = True
        if self.failed is not None:
            self._keep_what_was_written()
            if not self._raised:
                self._raised = True
                raise self.failed

    def _keep_what_was_written(self):
        """Cut the MCAP to its last complete chunk, index and end it, write metadata.yaml."""
        self._release_reserve()
        info = self.bag_info(self._committed)
        try:
            self._file.truncate(self._committed['size'])
            self._file.write(_summary_end(self.mcap_path, self._file.size, self._records))
            self._file.close()
            _write_metadata_yaml(self.bag_dir, info)
        except OSError as exc:
            if DiskFull.from_error(exc) is None:
                raise
            # Even the end does not fit: the chunks stay readable by a linear scan (Bag).
            with contextlib.suppress(OSError):
                self._file.truncate(self._committed['size'])
                self._file.close()
            _LOG.warning('%s: no space for the end of the bag (%s)', self.bag_dir, exc)
            return
        self.kept = info

    @contextlib.contextmanager
    def _disk_guard(self, filename=None):
        """Turn an ENOSPC/EDQUOT into :class:`DiskFull` and stop the writer."""
        try:
            yield
        except OSError as exc:
            full = DiskFull.from_error(exc, filename or self.mcap_path)
            if full is None:
                raise
            if self.failed is None:
                self.failed = full
            self._raised = True
            raise full from None

    def _snapshot(self):
        """Return the counts of what the file holds now (the messages of its chunks)."""
        return {'size': self._file.size, 'count': self._count, 'start': self._start_ns,
                'end': self._end_ns, 'topics': {t.name: t.count for t in self._topics.values()}}

    def _release_reserve(self):
        if self._reserve is not None:
            with contextlib.suppress(FileNotFoundError):
                self._reserve.unlink()
            self._reserve = None

    def bag_info(self, counts=None):
        """
        Return the rosbag2 metadata (the ``rosbag2_bagfile_information`` mapping).

        ``counts``: a snapshot of earlier counts (what a file cut at a chunk holds); default
        every message written.

        """
        if counts is None:
            counts = {'count': self._count, 'start': self._start_ns, 'end': self._end_ns,
                      'topics': {t.name: t.count for t in self._topics.values()}}
        start = counts['start'] or 0
        duration = (counts['end'] - counts['start']) if counts['count'] else 0
        rel = self.mcap_path.name
        return {
            'version': METADATA_VERSION,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': counts['count'],
            'topics_with_message_count': [
                {'topic_metadata': {
                    'name': t.name,
                    'type': t.type_name,
                    'serialization_format': 'cdr',
                    'offered_qos_profiles': yaml.safe_load(t.qos_yaml) if t.qos_yaml else [],
                    'type_description_hash': t.type_hash},
                 'message_count': counts['topics'].get(t.name, 0)}
                for t in self._topics.values()],
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [rel],
            'files': [{'path': rel,
                       'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': duration},
                       'message_count': counts['count']}],
            'custom_data': {},
            'ros_distro': ROS_DISTRO,
        }

    def _check_open(self):
        if self._closed:
            raise ValueError(f'bag {str(self.bag_dir)!r} is closed')
        if self.failed is not None:
            raise self.failed

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


# A Message record: opcode, length, channel id, sequence, log and publish time, then the data.
_MESSAGE_OVERHEAD = 1 + 8 + 2 + 4 + 8 + 8


def _index_records(path, size):
    """
    Index the records of the MCAP ``path`` before byte ``size`` (a record boundary).

    Reads only the record headers (no chunk is decompressed); returns the ChunkIndex and
    MetadataIndex records and the Statistics of what the file holds.

    """
    chunks, metas, counts = [], [], {}
    with open(path, 'rb') as f:
        pos = len(MCAP0_MAGIC)
        while pos + 9 <= size:
            f.seek(pos)
            head = f.read(9)
            opcode, length = head[0], int.from_bytes(head[1:], 'little')
            end = pos + 9 + length
            if opcode == Opcode.CHUNK:
                body = f.read(min(length, 4096))
                t0, t1, uncompressed = struct.unpack_from('<QQQ', body, 0)
                n = int.from_bytes(body[28:32], 'little')
                chunks.append(ChunkIndex(
                    message_start_time=t0, message_end_time=t1, chunk_start_offset=pos,
                    chunk_length=end - pos, message_index_offsets={}, message_index_length=0,
                    compression=body[32:32 + n].decode(), uncompressed_size=uncompressed,
                    compressed_size=int.from_bytes(body[32 + n:40 + n], 'little')))
            elif opcode == Opcode.MESSAGE_INDEX and chunks:
                body = f.read(6)
                channel = int.from_bytes(body[:2], 'little')
                counts[channel] = counts.get(channel, 0) + int.from_bytes(body[2:], 'little') // 16
                chunk = chunks[-1]
                chunk.message_index_offsets[channel] = pos
                chunk.message_index_length = end - chunk.chunk_start_offset - chunk.chunk_length
            elif opcode == Opcode.METADATA:
                n = int.from_bytes(f.read(4), 'little')
                metas.append(MetadataIndex(offset=pos, length=end - pos,
                                           name=f.read(n).decode()))
            pos = end
    stats = Statistics(
        attachment_count=0, channel_count=0, channel_message_counts=counts,
        chunk_count=len(chunks), message_count=sum(counts.values()),
        message_start_time=min((c.message_start_time for c in chunks), default=0),
        message_end_time=max((c.message_end_time for c in chunks), default=0),
        metadata_count=len(metas), schema_count=0)
    return chunks, metas, stats


def _summary_end(path, size, records):
    """
    Return the end of an MCAP cut at byte ``size``: data end, a summary, footer, magic.

    The summary (the Schema and Channel ``records`` registered, the statistics, chunk and
    metadata indexes of what the file holds) makes the cut file an indexed MCAP again, which
    every reader opens as a finished one. CRCs are 0 (not computed).

    """
    chunks, metas, stats = _index_records(path, size)
    stats.schema_count = sum(isinstance(r, Schema) for r in records)
    stats.channel_count = len(records) - stats.schema_count
    head = RecordBuilder()
    DataEnd(data_section_crc=0).write(head)
    summary_start = size + head.count
    summary, offsets = RecordBuilder(), []
    for opcode, group in ((Opcode.SCHEMA, [r for r in records if isinstance(r, Schema)]),
                          (Opcode.CHANNEL, [r for r in records if isinstance(r, Channel)]),
                          (Opcode.STATISTICS, [stats]), (Opcode.CHUNK_INDEX, chunks),
                          (Opcode.METADATA_INDEX, metas)):
        start = summary.count
        for record in group:
            record.write(summary)
        offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                     group_length=summary.count - start))
    offset_start = summary_start + summary.count
    for offset in offsets:
        offset.write(summary)
    Footer(summary_start=summary_start, summary_offset_start=offset_start,
           summary_crc=0).write(summary)
    return head.end() + summary.end() + MCAP0_MAGIC


def _write_metadata_yaml(bag_dir, info):
    with open(Path(bag_dir) / METADATA_FILE, 'w', encoding='utf-8') as out:
        yaml.safe_dump({'rosbag2_bagfile_information': info}, out, sort_keys=False)


def hold_space(path, size):
    """Create ``path`` holding ``size`` bytes of disk (allocated, not sparse)."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    try:
        try:
            os.posix_fallocate(fd, 0, size)
        except OSError as exc:
            if exc.errno not in (errno.EOPNOTSUPP, errno.EINVAL):
                raise
            os.write(fd, bytes(size))  # a file system without fallocate
    except OSError:
        os.close(fd)
        with contextlib.suppress(OSError):
            os.unlink(path)
        raise
    os.close(fd)


class _RecordFile:
    """
    The MCAP file, unbuffered.

    Each write (the mcap writer writes whole records) reaches the OS before it returns, and
    ``size`` counts the bytes of the writes that completed, so a failed write can be cut off
    again (:meth:`truncate`).

    """

    def __init__(self, path):
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self.size = 0

    def write(self, data):
        view = memoryview(data)
        while view:
            view = view[os.write(self._fd, view):]  # a short write: the rest again
        self.size += len(data)
        return len(data)

    def tell(self):
        return self.size

    def flush(self):
        pass

    def truncate(self, size):
        os.ftruncate(self._fd, size)
        os.lseek(self._fd, size, os.SEEK_SET)
        self.size = size

    def close(self):
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def _library_identifier():
    try:
        version = importlib.metadata.version('aff_sim')
    except importlib.metadata.PackageNotFoundError:
        version = 'unknown'
    try:
        mcap_version = importlib.metadata.version('mcap')
    except importlib.metadata.PackageNotFoundError:
        mcap_version = 'unknown'
    return f'aff_sim {version} bag.py (mcap-python {mcap_version})'


# --------------------------------------------------------------------------------------------
# Readers

_RECORD_HEAD = struct.Struct('<BQ')  # opcode, length of the record's content
_MESSAGE_FIELDS = struct.Struct('<HIQQ')  # channel id, sequence, log time, publish time [ns]


def _chunk_messages(chunk):
    """
    Return ``[(channel_id, log_time_ns, publish_time_ns, data)]`` of a Chunk, in file order.

    The MCAP record layout read with two struct calls a record: the mcap package's own
    record reader parses field by field, 5-10 times slower, and a run's summary reads every
    message of a bag. Other records in the chunk (schemas, channels) are skipped: the
    summary section holds them. Chunks compressed otherwise than as this project writes
    them (zstd, or not at all) are read by the mcap package.
    """
    if chunk.compression == 'zstd':
        data = zstandard.decompress(chunk.data, chunk.uncompressed_size)
    elif not chunk.compression:
        data = chunk.data
    else:
        return [(m.channel_id, m.log_time, m.publish_time, m.data)
                for m in breakup_chunk(chunk) if isinstance(m, Message)]
    messages, offset, end = [], 0, len(data)
    while offset < end:
        opcode, length = _RECORD_HEAD.unpack_from(data, offset)
        body = offset + _RECORD_HEAD.size
        if opcode == Opcode.MESSAGE:
            channel, _, log_time, publish_time = _MESSAGE_FIELDS.unpack_from(data, body)
            messages.append((channel, log_time, publish_time,
                             data[body + _MESSAGE_FIELDS.size:body + length]))
        offset = body + length
    return messages


class Bag:
    """
    A bag opened for reading: the directory (with or without metadata.yaml) or a bare .mcap.

    An unfinished MCAP (crashed writer, no summary) is read by a linear scan as far as its
    last complete chunk; :attr:`complete` is then False and :attr:`recovered_count` says how
    many messages were recovered.

    ``in_memory=True`` reads a complete bag's messages once, at the first read, and keeps
    them: a reader that goes over several topic sets (a run's summary) then decompresses and
    parses the file once instead of once a set. Off by default: a long bag replayed needs
    no more memory than a chunk.

    """

    def __init__(self, path, in_memory=False):
        path = Path(path)
        if path.is_dir():
            files = sorted(path.glob('*.mcap'))
            meta = path / METADATA_FILE
            if meta.is_file():
                info = yaml.safe_load(meta.read_text(encoding='utf-8'))
                rel = info['rosbag2_bagfile_information'].get('relative_file_paths') or []
                files = [path / r for r in rel] or files
            if len(files) != 1:
                raise FileNotFoundError(
                    f'bag {str(path)!r}: expected one .mcap file, found {len(files)}')
            self.bag_dir, self.mcap_path = path, files[0]
        elif path.is_file():
            self.bag_dir, self.mcap_path = path.parent, path
        else:
            raise FileNotFoundError(f'bag {str(path)!r} does not exist')
        self.metadata_path = self.bag_dir / METADATA_FILE
        self._summary = self._read_summary()
        self.complete = self._summary is not None
        self.recovered_count = None
        self._scan = None
        self.in_memory = in_memory
        self._kept = None  # in_memory: (file order, log-time order) of the message tuples

    def _read_summary(self):
        with open(self.mcap_path, 'rb') as stream:
            stream.seek(0, os.SEEK_END)
            if stream.tell() < 2 * len(MCAP0_MAGIC):
                return None
            stream.seek(-len(MCAP0_MAGIC), os.SEEK_END)
            if stream.read() != MCAP0_MAGIC:
                return None  # no closing magic: the writer did not finish
            stream.seek(0)
            try:
                summary = make_reader(stream).get_summary()
            except Exception as exc:  # noqa: B902 -- a damaged footer means no usable summary
                _LOG.debug('no summary in %s: %r', self.mcap_path, exc)
                return None
        return summary if summary is not None and summary.statistics is not None else None

    def _scan_records(self):
        """Read every record up to the first damaged one: (schemas, channels, msgs, metas)."""
        if self._scan is not None:
            return self._scan
        schemas, channels, messages, metadata = {}, {}, [], {}
        with open(self.mcap_path, 'rb') as stream:
            records = StreamReader(stream, skip_magic=False).records
            try:
                for record in records:
                    if isinstance(record, Schema):
                        schemas[record.id] = record
                    elif isinstance(record, Channel):
                        channels[record.id] = record
                    elif isinstance(record, Message):
                        messages.append(record)
                    elif isinstance(record, Metadata):
                        metadata[record.name] = dict(record.metadata)
            except Exception as exc:  # noqa: B902 -- any damage ends the readable part
                _LOG.debug('scan of %s stopped: %r', self.mcap_path, exc)
        self.recovered_count = len(messages)
        if not self.complete:
            _LOG.warning('bag %s is unfinished (no MCAP summary): recovered %d messages',
                         self.mcap_path, len(messages))
        self._scan = (schemas, channels, messages, metadata)
        return self._scan

    def topics(self):
        """Return ``{topic: type_name}``."""
        if self.complete:
            channels, schemas = self._summary.channels, self._summary.schemas
        else:
            schemas, channels, _, _ = self._scan_records()
        return {c.topic: schemas[c.schema_id].name for c in channels.values()}

    def message_counts(self):
        """Return ``{topic: message count}`` (from the MCAP statistics, else by scanning)."""
        if self.complete:
            stats = self._summary.statistics
            return {c.topic: stats.channel_message_counts.get(c.id, 0)
                    for c in self._summary.channels.values()}
        _, channels, messages, _ = self._scan_records()
        counts = {c.topic: 0 for c in channels.values()}
        for message in messages:
            counts[channels[message.channel_id].topic] += 1
        return counts

    def mcap_metadata(self):
        """Return the MCAP Metadata records as ``{name: {key: value}}``."""
        if not self.complete:
            return dict(self._scan_records()[3])
        with open(self.mcap_path, 'rb') as stream:
            return {m.name: dict(m.metadata) for m in make_reader(stream).iter_metadata()}

    def bag_info(self):
        """Return metadata.yaml's ``rosbag2_bagfile_information`` mapping, or None."""
        if not self.metadata_path.is_file():
            return None
        info = yaml.safe_load(self.metadata_path.read_text(encoding='utf-8'))
        return info['rosbag2_bagfile_information']

    def raw_messages(self, topics=None, log_time_order=True):
        """
        Yield ``(topic, type_name, log_time_ns, publish_time_ns, cdr_bytes)``.

        In log-time order (ties in file order) by default. An unfinished bag is read into
        memory to sort it; pass ``log_time_order=False`` for file order.

        """
        wanted = None if topics is None else set([topics] if isinstance(topics, str)
                                                 else topics)
        if self.complete:
            if self.in_memory:
                in_file_order, in_log_order = self._kept_messages()
                messages = in_log_order if log_time_order else in_file_order
            else:
                messages = self._chunked_messages(log_time_order)
            for message in messages:
                if wanted is None or message[0] in wanted:
                    yield message
            return
        schemas, channels, messages, _ = self._scan_records()
        if log_time_order:
            messages = sorted(messages, key=lambda m: m.log_time)
        for message in messages:
            channel = channels[message.channel_id]
            if wanted is None or channel.topic in wanted:
                yield (channel.topic, schemas[channel.schema_id].name, message.log_time,
                       message.publish_time, message.data)

    def _chunked_messages(self, log_time_order):
        """
        Yield every message tuple of a complete bag, read a chunk at a time.

        File order, or log-time order with ties in file order: chunks are opened in the
        order of their first log time, and a message goes out once no chunk still unopened
        can hold an earlier one (the mcap package's merge, at a few struct calls a message).
        """
        summary = self._summary
        if not summary.chunk_indexes and summary.statistics.message_count:
            yield from self._library_messages(log_time_order)  # messages outside chunks
            return
        names = {cid: (c.topic, summary.schemas[c.schema_id].name if c.schema_id else None)
                 for cid, c in summary.channels.items()}
        with open(self.mcap_path, 'rb') as stream:
            def read(index):
                stream.seek(index.chunk_start_offset + _RECORD_HEAD.size)
                return [names[channel] + (log_time, publish_time, data)
                        for channel, log_time, publish_time, data
                        in _chunk_messages(Chunk.read(ReadDataStream(stream)))]
            if not log_time_order:
                for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
                    yield from read(index)
                return
            unopened = sorted(summary.chunk_indexes,
                              key=lambda c: (c.message_start_time, c.chunk_start_offset))
            pending, k = [], 0  # heap of (log time, chunk offset, index in chunk, message)
            while pending or k < len(unopened):
                if k < len(unopened) and (not pending or
                                          unopened[k].message_start_time <= pending[0][0]):
                    offset = unopened[k].chunk_start_offset
                    for i, message in enumerate(read(unopened[k])):
                        heapq.heappush(pending, (message[2], offset, i, message))
                    k += 1
                else:
                    yield heapq.heappop(pending)[3]

    def _library_messages(self, log_time_order):
        with open(self.mcap_path, 'rb') as stream:
            for schema, channel, message in make_reader(stream).iter_messages(
                    log_time_order=log_time_order):
                yield (channel.topic, schema.name if schema else None, message.log_time,
                       message.publish_time, message.data)

    def _kept_messages(self):
        """Read every message once (in_memory); return it in file and in log-time order."""
        if self._kept is None:
            in_file_order = list(self._chunked_messages(log_time_order=False))
            # sorted() is stable: ties stay in file order, as the streaming path keeps them
            self._kept = in_file_order, sorted(in_file_order, key=lambda m: m[2])
        return self._kept

    def messages(self, topics=None, log_time_order=True):
        """Yield ``(topic, log_time_ns, message)`` with the message deserialised by rclpy."""
        from rclpy.serialization import deserialize_message
        classes = {}
        for topic, type_name, log_time, _, data in self.raw_messages(topics, log_time_order):
            if type_name not in classes:
                classes[type_name] = get_message_class(type_name)
            yield topic, log_time, deserialize_message(data, classes[type_name])


def open_bag(path, in_memory=False):
    """Open a bag directory or a bare .mcap file for reading; return a :class:`Bag`."""
    return Bag(path, in_memory)


def read_messages(path, topics=None):
    """Yield ``(topic, log_time_ns, message)`` of a bag (directory or .mcap), in log-time order."""
    yield from open_bag(path).messages(topics)


def read_metadata(path):
    """Return the bag's MCAP Metadata records ``{name: {key: value}}`` (run config, seed, ...)."""
    return open_bag(path).mcap_metadata()


def read_bag_info(path):
    """Return metadata.yaml's ``rosbag2_bagfile_information`` (what ``ros2 bag info`` shows)."""
    return open_bag(path).bag_info()


def message_counts(path):
    """Return ``{topic: message count}`` of a bag (directory or .mcap)."""
    return open_bag(path).message_counts()
