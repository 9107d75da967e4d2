"""`cams benchmark`: the paper's Table 2 on the built-in data (or a dataset folder).

- :mod:`cams.benchmark.runner`: the test instances (cases), every method run and scored on
  each in worker processes or Ray tasks, resumable;
- :mod:`cams.benchmark.table`: the table in the paper's layout, with its published figures
  beside ours, and a contact sheet of one sequence per method and category.
"""

from cams.benchmark.runner import (
    BENCHMARK_METHODS,
    Case,
    builtin_cases,
    check_checkpoints,
    dataset_cases,
    motion_cases,
    motion_goals,
    run_benchmark,
    run_case,
)
from cams.benchmark.table import (
    PAPER,
    benchmark_table,
    contact_sheet_image,
    method_seconds,
    table_markdown,
)

__all__ = [
    "BENCHMARK_METHODS",
    "PAPER",
    "Case",
    "benchmark_table",
    "builtin_cases",
    "check_checkpoints",
    "contact_sheet_image",
    "dataset_cases",
    "method_seconds",
    "motion_cases",
    "motion_goals",
    "run_benchmark",
    "run_case",
    "table_markdown",
]
