"""What a run's numbers depend on besides its configuration: the software stack, the CPU that XLA compiled for
and how many of its cores the process may use (XLA partitions some loops by that count). A run records it in
its ``config.toml`` (table ``[provenance]``, which a configuration read back ignores): per-seed numbers are
exact only for the same record, while distributions over seeds carry across machines.
"""

from __future__ import annotations

import os
import platform
import re
import sys
from importlib import metadata
from pathlib import Path

ISA_ORDER = ("SSE4_2", "AVX", "AVX2", "AVX512")
"""x86-64 instruction sets in the order XLA's ``--xla_cpu_max_isa`` caps them."""
_CPU_FLAGS = {"avx512f": "AVX512", "avx2": "AVX2", "avx": "AVX", "sse4_2": "SSE4_2"}


def _cpuinfo() -> tuple[str, str]:
    """The CPU's model name and its best instruction set of :data:`ISA_ORDER` (Linux; else what platform says)."""
    try:
        text = Path("/proc/cpuinfo").read_text()  # closed at once: no ResourceWarning in the user's process
    except OSError:
        return platform.processor() or platform.machine(), platform.machine()
    model = re.search(r"^model name\s*:\s*(.+)$", text, re.M)
    flag_line = re.search(r"^flags\s*:\s*(.+)$", text, re.M)
    flags = set(flag_line.group(1).split()) if flag_line else set()
    best = next((isa for flag, isa in _CPU_FLAGS.items() if flag in flags), platform.machine())
    return (model.group(1).strip() if model else platform.machine()), best


def xla_isa(host_isa: str, xla_flags: str) -> str:
    """The instruction set XLA compiles for: the host's, or the cap in ``xla_flags`` if that is lower."""
    cap = re.search(r"--xla_cpu_max_isa=(\w+)", xla_flags)
    if cap is None or host_isa not in ISA_ORDER:
        return host_isa
    wanted = cap.group(1).upper()
    if wanted not in ISA_ORDER:
        return f"{host_isa} (cap {wanted})"
    return ISA_ORDER[min(ISA_ORDER.index(host_isa), ISA_ORDER.index(wanted))]


def _version(package: str) -> str:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return "not installed"


def commit() -> str:
    """The git commit of invpend's source tree ('+dirty' with uncommitted changes; 'unknown' outside a git
    checkout, such as an installed wheel)."""
    import subprocess

    here = os.path.dirname(os.path.abspath(__file__))
    try:
        head = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=here, capture_output=True, text=True,
                              timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head + ("+dirty" if dirty else "")


def record() -> dict[str, str]:
    """The provenance of numbers computed in this process now."""
    cpu, host = _cpuinfo()
    flags = os.environ.get("XLA_FLAGS", "")
    return {
        "invpend": _version("invpend"),
        "python": platform.python_version(),
        **{p: _version(p) for p in ("jax", "jaxlib", "numpy", "flax", "optax")},
        "platform": f"{sys.platform}-{platform.machine()}",
        "cpu": cpu,
        "xla_isa": xla_isa(host, flags),
        "xla_flags": flags,
        "cpus": str(cores()),
    }


def cores() -> int:
    """How many cores this process may run on: its affinity (``taskset``, a container's or a batch job's CPU set)
    where the system tells it, else the machine's count."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1
