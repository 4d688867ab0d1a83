"""freeze_startup_objects: collect once, then freeze what is alive (node processes, realtime)."""

import gc

from alqg_ros.ros.node_common import freeze_startup_objects


def test_live_objects_are_frozen_and_a_full_collection_no_longer_scans_them():
    gc.unfreeze()
    try:
        tracked = len(gc.get_objects())
        frozen = freeze_startup_objects()
        assert frozen == gc.get_freeze_count() > 0.5 * tracked
        assert len(gc.get_objects()) < tracked - frozen / 2  # what a collection still scans
    finally:
        gc.unfreeze()  # leave the test process as it was
