"""Files in and out, checked the same way everywhere: one function per check.

- :mod:`twin.io.files`: one file at a time. Outputs checked before any work (:func:`check_output_path`,
  :func:`check_output_dir`) and written atomically (:func:`atomic_path`); inputs checked before they are
  read (:func:`check_input_file`) and read as one sentence per refusal (:func:`read_input_text`,
  :func:`read_toml`, :func:`read_json`); values quoted in messages by :func:`brief`.
- :mod:`twin.io.outputs`: a command's outputs together. Every path it will write is planned
  (:class:`Planned`) and checked distinct (:func:`check_distinct`) before it writes any; default outputs
  go to a new folder each run (:func:`new_run_folder`: ``logs/<command>/<time>/``, ``latest`` the newest).
- :mod:`twin.io.tables`: numbers in text and tables. One grammar of numbers (:func:`parse_number`,
  :data:`NUMERAL`), the one reader of every CSV table (:func:`read_csv`, :class:`CsvTable`) and one check
  of what a column may hold (:func:`check_values` with a :class:`Quantity`, :func:`check_sample_period`).

Every name is imported from here (``from twin.io import read_csv``); the three modules are where each lives.
"""

from __future__ import annotations

TWIN_VERSION = "0.1.0"
"""The twin's version (``twin.__version__``, pyproject's): on the lowest floor so every study's id can carry it."""

from twin.io.files import (  # noqa: E402 (below the version, which nothing here needs)
    OutputError,
    atomic_path,
    brief,
    check_input_file,
    check_name,
    check_output_dir,
    check_output_path,
    parse_json,
    read_input_bytes,
    read_input_text,
    read_json,
    read_toml,
    shown,
    write_json_atomic,
    write_text_atomic,
)
from twin.io.outputs import (  # noqa: E402
    LATEST,
    SQLITE_SIDE_FILES,
    Planned,
    check_distinct,
    latest_run,
    new_run_folder,
    resolved,
    run_stamp,
)
from twin.io.tables import (  # noqa: E402
    ANGLE_DEG,
    COMMAND_V,
    DECIMAL,
    MAX_DIGITS,
    MAX_SAMPLE_PERIOD_S,
    MIN_SAMPLE_PERIOD_S,
    MOTOR_ANGLE_RAD,
    NOT_FINITE,
    NUMERAL,
    POSITION_MM,
    TIME_S,
    CsvTable,
    Quantity,
    check_sample_period,
    check_unique,
    check_values,
    parse_number,
    read_csv,
    split_list,
)

__all__ = [
    "TWIN_VERSION", "OutputError", "atomic_path", "brief", "check_input_file", "check_name", "check_output_dir",
    "check_output_path", "parse_json", "read_input_bytes", "read_input_text", "read_json", "read_toml", "shown",
    "write_json_atomic", "write_text_atomic", "LATEST", "SQLITE_SIDE_FILES", "Planned", "check_distinct",
    "latest_run", "new_run_folder", "resolved", "run_stamp", "ANGLE_DEG", "COMMAND_V", "DECIMAL", "MAX_DIGITS",
    "MAX_SAMPLE_PERIOD_S", "MIN_SAMPLE_PERIOD_S", "MOTOR_ANGLE_RAD", "NOT_FINITE", "NUMERAL", "POSITION_MM",
    "TIME_S", "CsvTable", "Quantity", "check_sample_period", "check_unique", "check_values", "parse_number",
    "read_csv", "split_list",
]
