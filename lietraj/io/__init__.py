"""Files: a solve's result (``.npz``, :mod:`.results`) and a trajectory in the CSV / JSON layouts of
docs/verification.md (:mod:`.trajectory`). Both name the robot's files portably (:func:`robot_paths`)."""

from .results import (ARRAY_FIELDS, FORMAT, FORMAT_VERSION, OPTIONAL_ARRAY_FIELDS, SCALAR_FIELDS, atomic_write, load_result,
                      read_metadata, robot_paths, save_result, versions)
from .trajectory import (TRAJECTORY_FORMAT, TRAJECTORY_METADATA, check_csv_columns, csv_header, export_csv, export_json,
                         load_trajectory, trajectory_metadata, trajectory_result)

__all__ = ["ARRAY_FIELDS", "FORMAT", "FORMAT_VERSION", "OPTIONAL_ARRAY_FIELDS", "SCALAR_FIELDS", "TRAJECTORY_FORMAT",
           "TRAJECTORY_METADATA", "atomic_write", "check_csv_columns", "csv_header", "export_csv", "export_json", "load_result",
           "load_trajectory", "read_metadata", "robot_paths", "save_result", "trajectory_metadata", "trajectory_result", "versions"]
