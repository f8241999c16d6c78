"""
The bag a command reads (``aff-sitl replay/resim/plot``): opened, checked, explained.

Every command that reads a bag goes through :func:`open_input`, so bad input gets the same
treatment everywhere: a missing path, a file that is not an MCAP, a bag with nothing
readable, or a bag without the topics the command needs raises :class:`BadInput` (the CLI
prints it as one line and exits 2, before anything is written). A truncated bag (a crashed
recorder: no MCAP summary) is recovered up to its last complete chunk; :func:`open_input`
says so, with how many messages and how much sim time were recovered, and goes on.
"""

import os
from pathlib import Path
import sys

from mcap.writer import MCAP0_MAGIC

from . import bag


class BadInput(Exception):
    """The input of a command is unusable; the message says why (exit code 2)."""


def _mcap_file(path):
    """Return the MCAP file of a bag directory or a file path; BadInput if there is none."""
    path = Path(path)
    if not path.exists():
        raise BadInput(f'{path}: no such file or directory')
    if path.is_dir():
        try:
            return bag.open_bag(path).mcap_path
        except FileNotFoundError as exc:
            raise BadInput(f'{path}: not a bag directory ({exc})') from None
        except Exception as exc:  # noqa: B902 -- a damaged metadata.yaml, say
            raise BadInput(f'{path}: unreadable bag directory ({exc})') from None
    return path


def open_input(path, needed_topics=(), command='', stream=sys.stderr):
    """
    Open the bag at ``path`` (directory or .mcap) for ``command``; return the Bag.

    Raises BadInput when the path is missing, the file is not an MCAP, nothing is readable,
    or a topic of ``needed_topics`` has no message. A truncated bag is recovered: one
    line on ``stream`` tells how many messages and up to which sim time.

    """
    mcap_file = _mcap_file(path)
    try:
        with open(mcap_file, 'rb') as f:
            head = f.read(len(MCAP0_MAGIC))
    except OSError as exc:
        raise BadInput(f'{mcap_file}: cannot read ({exc.strerror})') from None
    if head != MCAP0_MAGIC:
        raise BadInput(f'{mcap_file}: not an MCAP file (it does not start with the MCAP '
                       'magic bytes)')
    try:
        opened = bag.open_bag(path)
        counts = opened.message_counts()
    except Exception as exc:  # noqa: B902 -- any reader failure is bad input here
        raise BadInput(f'{path}: unreadable MCAP ({exc})') from None
    if not opened.complete:
        total = sum(counts.values())
        if total == 0:
            raise BadInput(f'{mcap_file}: truncated MCAP with no readable message')
        end_ns = max(m[2] for m in opened.raw_messages(log_time_order=False))
        stream.write(f'aff-sitl: warning: {mcap_file} is truncated (no MCAP summary, the '
                     f'recorder did not finish); recovered {total} messages up to '
                     f't = {end_ns * 1e-9:.2f} s, using them\n')
    require_topics(opened, needed_topics, path, command)
    return opened


def require_topics(opened, topics, path, command=''):
    """Raise BadInput naming the topics of ``topics`` without a message in the bag."""
    counts = opened.message_counts()
    missing = [t for t in topics if not counts.get(t)]
    if missing:
        what = f' (aff-sitl {command} needs them)' if command else ''
        raise BadInput(f'{path}: no messages on {", ".join(missing)}{what}')


def check_output_dir(out_dir):
    """Raise BadInput if ``out_dir`` already holds a bag (nothing is overwritten)."""
    if os.path.isdir(out_dir) and any(
            name == bag.METADATA_FILE or name.endswith('.mcap') for name in os.listdir(out_dir)):
        raise BadInput(f'{out_dir} already holds a bag; choose another --out')
