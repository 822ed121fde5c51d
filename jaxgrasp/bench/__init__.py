"""The multi-start benchmark behind `jaxgrasp bench`: a scene suite, batched sharded solves, JSONL and summaries."""

from .runner import BenchSettings as BenchSettings
from .runner import bench_problem as bench_problem
from .runner import run_bench as run_bench
from .suite import load_suite as load_suite
from .suite import random_task as random_task
