"""
ROS domains of runs: each run (and each replay or test graph) holds a ROS_DOMAIN_ID of its own.

A lease is an exclusive ``flock`` on ``<tmp>/aff-sitl-domains/<id>.lock``, so parallel runs on
one machine never share a domain, and the lock goes with the process that held it.
"""

import fcntl
import os
import tempfile


class DomainUnavailable(Exception):
    """No free ROS_DOMAIN_ID, or the requested one is held by another run."""


class DomainLease:
    """A ROS_DOMAIN_ID that no other run on this machine holds (flock on a lock file)."""

    def __init__(self, requested=None):
        self.domain_id = None
        self._file = None
        lock_dir = os.path.join(tempfile.gettempdir(), 'aff-sitl-domains')
        os.makedirs(lock_dir, exist_ok=True)
        candidates = [requested] if requested is not None else range(1, 102)
        for domain in candidates:
            f = open(os.path.join(lock_dir, f'{domain}.lock'), 'w')
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                f.close()
                continue
            self.domain_id, self._file = domain, f
            return
        raise DomainUnavailable('no free ROS_DOMAIN_ID (1-101) on this machine'
                        if requested is None else f'ROS_DOMAIN_ID {requested} is in use')

    def release(self):
        """Give the domain back."""
        if self._file:
            self._file.close()
            self._file = None


FASTDDS_PROFILE = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'fastdds_profile.xml')
"""The run's Fast DDS participant profile: quicker discovery announcements (see the file)."""


def run_environment(domain_id, log_dir):
    """Return the environment of every process of a run (also used by tests)."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE', FASTDDS_PROFILE)  # the user's wins
    env['RMW_IMPLEMENTATION'] = 'rmw_fastrtps_cpp'
    env['ROS_LOG_DIR'] = os.path.join(log_dir, 'ros')
    env['PYTHONUNBUFFERED'] = '1'
    env.pop('ROS_LOCALHOST_ONLY', None)
    return env
