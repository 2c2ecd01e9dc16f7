"""Walk importers, one module per recording format; each returns ``(Walk, ImportReport)``.

``android`` (the KAIST folder layout), ``getsensordata`` (the GetSensorData app's log) and
``per_sensor_csv`` (one CSV per sensor) read their files into streams; ``assemble`` puts the streams on
one time base (:mod:`sessions.align`) and builds the walk and its truth.
"""

from __future__ import annotations

from .android import import_walk_android
from .getsensordata import import_walk_getsensordata
from .per_sensor_csv import import_walk_csv

__all__ = ["import_walk_android", "import_walk_csv", "import_walk_getsensordata"]
