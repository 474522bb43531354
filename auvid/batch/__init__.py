"""Batch runs over payload configurations: fit and design each, in parallel, with gates.

A manifest (:func:`auvid.config.load_manifest`) lists the configurations; :func:`run_batch`
runs them, :func:`evaluate_gates` judges each design, :func:`write_outputs` writes the
reports and summaries, and :func:`exit_code` says what CI should do.
"""

from auvid.batch.gates import GateResult, evaluate_gates
from auvid.batch.outputs import write_outputs
from auvid.batch.result import (
    EXIT_GATE_FAILED,
    EXIT_OK,
    EXIT_RUN_FAILED,
    JobResult,
    exit_code,
)
from auvid.batch.runner import run_batch, run_job
from auvid.config.manifest import (
    Gates,
    Job,
    Manifest,
    load_manifest,
    manifest_from_configs,
    with_overrides,
)

__all__ = [
    "Gates",
    "Job",
    "Manifest",
    "load_manifest",
    "manifest_from_configs",
    "with_overrides",
    "JobResult",
    "run_job",
    "run_batch",
    "GateResult",
    "evaluate_gates",
    "exit_code",
    "write_outputs",
    "EXIT_OK",
    "EXIT_RUN_FAILED",
    "EXIT_GATE_FAILED",
]
