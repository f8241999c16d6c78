"""What every process of a run does on its way out."""

import atexit
import gc


def spare_final_collection():
    """
    At this process's exit, leave the objects still alive out of the last garbage collection.

    At exit Python collects every object still held; with numba's type registries loaded
    that alone took about 0.5 s per process. The processes do what must be done on the way
    out explicitly (bag closed, nodes destroyed, rclpy shut down) before they return; the
    exit handler then freezes what is left (:func:`gc.freeze`), which the exit's ordinary
    teardown frees without the collection. Several calls register one handler.
    """
    atexit.unregister(gc.freeze)
    atexit.register(gc.freeze)
