"""proxsuite's QP solvers, always from its portable (SSE2) build, so a solve repeats exactly.

proxsuite picks its AVX2 or AVX-512 build at import where the CPU has it. The results of those
builds depend on where the heap placed the solver's workspace: fresh solvers given the same
problem return one of two solutions that differ in the last bits (measured here: 60 fresh
solvers, 31/29 split between two results on the AVX2 build, 35/25 on AVX-512; the portable
build 60/60 identical — its 16-byte packets are always aligned). Last bits that differ at tick 0
make a lockstep run a different run. The portable build costs the WBC nothing measurable
(``python -m bench.wbc``: proxsuite p50 0.025-0.040 ms on either build; BENCHMARKS.md, "The lean
loop").

Import ``proxqp`` from here, never ``proxsuite`` directly: once a process has loaded one build,
loading another aborts it.
"""

from __future__ import annotations

import sys
import types


def _import_portable_build() -> types.ModuleType:
    if "proxsuite" not in sys.modules:
        # proxsuite chooses its build from these two checks (its __init__); answer "no" to both
        cpu_checks = types.ModuleType("proxsuite.instructionset")
        cpu_checks.has_AVX512F = lambda: False
        cpu_checks.has_AVX2 = lambda: False
        sys.modules["proxsuite.instructionset"] = cpu_checks
        try:
            import proxsuite
        finally:
            del sys.modules["proxsuite.instructionset"]
    import proxsuite

    build = proxsuite._submodule.__name__
    if build != "proxsuite.proxsuite_pywrap":
        raise ImportError(f"proxsuite was imported before vaeloco.shared.proxqp and loaded "
                          f"{build}: import proxqp from vaeloco.shared.proxqp first, so that "
                          "solves repeat")
    return proxsuite


proxqp = _import_portable_build().proxqp
