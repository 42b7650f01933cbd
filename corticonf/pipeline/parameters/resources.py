"""What each workflow job asks a scheduler for: memory (MB) and run time (minutes).

Scaled from the measured per-stage time and peak memory (Snakemake's own ``benchmark:``
records, median of 3 runs, each job's Python start-up included: the per-stage chain in
``reports/native_pipeline.md``, the second table; the optional and study-level rules in
``reports/native_pipeline_resources.md``) at 10,242 and 163,842 vertices, by the vertex count
that the validation checkpoint records (``inputs.json``, ``topology.n_vertices``): a power law
through the two measurements, at least linear beyond the larger one. A per-hemisphere job is
scaled by its hemisphere, a subject's QC page by both, the study summary's time by the study's
total vertices and its memory by its largest hemisphere (it holds one at a time). The request
is the measurement with margins a shared cluster node needs: memory ``2 x measured + 300 MB``,
time ``20 x measured``, at least 5 minutes; each retry (``attempt``) asks for that many times
more. The workflow's rules read :func:`job_resources` (``workflow/rules/common.smk``), and
every stage is ended at its ``runtime`` (``corticonf --time-limit``), recorded as failed for
its subject.

The local rules (``localrules`` in ``workflow/rules/inputs.smk``: the sample, discovery, the
dataset's description files) run where Snakemake runs, never on a cluster node; their fixed
requests are checked against :data:`MEASURED_LOCAL` by the tests.
"""

from __future__ import annotations

import math

#: vertex counts of the two measured meshes (fsaverage5 and its Loop subdivision x2)
MEASURED_VERTICES = (10_242, 163_842)
#: rule: (peak MB at each measured size, seconds at each)
MEASURED: dict[str, tuple[tuple[float, float], tuple[float, float]]] = {
    "clean": ((135, 359), (1.63, 6.43)),
    "curvature": ((74, 271), (1.32, 11.85)),
    "parametrize": ((125, 496), (2.27, 13.00)),
    "untrusted": ((48, 53), (0.58, 0.70)),
    "inpaint": ((78, 120), (1.23, 1.68)),
    "denoise": ((45, 55), (0.84, 0.90)),
    "sulci": ((145, 284), (5.84, 5.36)),
    "qc": ((188, 318), (5.49, 7.59)),
    # reports/native_pipeline_resources.md
    "reference_map": ((46, 46), (1.36, 1.12)),
    "freesurfer": ((48, 55), (0.84, 1.04)),
    "fluid": ((489, 1673), (35.36, 281.45)),
    "summary": ((69, 182), (0.76, 1.78)),
}
#: the local rules' measured peak MB and seconds, at the larger size measured
#: (reports/native_pipeline_resources.md): their fixed requests must cover these
MEASURED_LOCAL: dict[str, tuple[float, float]] = {
    "sample": (46, 0.97),
    "validate": (97, 1.18),
    "dataset_description": (46, 1.40),
    "bidsignore": (3, 0.02),
}
MEMORY_FACTOR, MEMORY_BASE_MB = 2.0, 300.0
TIME_FACTOR, MIN_RUNTIME_MIN = 20.0, 5


def _scaled(n: float, values: tuple[float, float]) -> float:
    low_n, high_n = MEASURED_VERTICES
    low, high = values
    p = math.log(max(high, 1e-9) / max(low, 1e-9)) / math.log(high_n / low_n)
    if n > high_n:
        return high * (n / high_n) ** max(p, 1.0)
    return max(low, low * (n / low_n) ** p)


def job_resources(rule: str, n_vertices: int, attempt: int = 1) -> dict[str, int]:
    """``{"mem_mb": ..., "runtime": ...}`` of one job of ``rule`` on ``n_vertices``.

    Parameters
    ----------
    rule : str
        A key of :data:`MEASURED`.
    n_vertices : int
        Vertices of the surface(s) the job reads (a subject's QC page: both hemispheres).
    attempt : int
        Snakemake's attempt number (1 on the first run): each retry asks for more.

    Returns
    -------
    dict
        ``mem_mb`` (MB, a multiple of 100) and ``runtime`` (minutes).
    """
    if rule not in MEASURED:
        raise ValueError(f"no resource model for rule {rule!r}: add it to MEASURED")
    if n_vertices < 1 or attempt < 1:
        raise ValueError(f"n_vertices and attempt must be >= 1, got {n_vertices}, {attempt}")
    memory, seconds = MEASURED[rule]
    mem = (MEMORY_FACTOR * _scaled(n_vertices, memory) + MEMORY_BASE_MB) * attempt
    minutes = max(MIN_RUNTIME_MIN, math.ceil(TIME_FACTOR * _scaled(n_vertices, seconds) / 60))
    return {"mem_mb": int(100 * math.ceil(mem / 100)), "runtime": int(minutes * attempt)}
