"""The reservoir's window features as a native XLA kernel, for the window pipeline.

One active window is a chain of N_l matrix-vector products per seed, each seed with its
own W_r: memory traffic, not arithmetic, bounds it (a dense 400 x 400 W_r is 0.64 MB per
product). W_r is 10 % dense, so ``esn_kernel.cc`` keeps only its nonzeros, packed by
``pack`` in slices of 16 rows by groups of 32 or 8 columns (the layout is described there),
and runs the recurrence of every seed inside the jitted pipeline as an XLA FFI call. The
sums are W_r h over the same nonzeros as XLA's dense product, in another order: features
agree to float32 rounding (``tests/agent/test_reservoir.py``). Pre-learning's many windows
per seed go 16 or 8 at a time (the same features, bit for bit, as one at a time), so that the
centroids are fitted on the features ``act()`` computes (on the beam at 0.6 of the cost of
XLA's dense recurrence over all of a seed's windows at once, docs/performance.md).

The kernel is compiled with the machine's C++ compiler on first use (``$CXX``, else
``g++``), for this CPU (``-march=native``: AVX-512 where the CPU has it, else AVX2 and FMA,
the portable loops' very sums in vector registers), into ``<cache>/kernels``
(``agent/compilation_cache.py``), once per source, CPU and jaxlib version.

Its tanh (``tanh()`` says which): glibc's libmvec on AVX-512, within 4 ulp of the scalar
tanhf. On AVX2, the portable build's scalar tanhf, bit for bit: ``fmu_build/runtime/tanhf_avx2.h``
(the controller FMU's, the same code in both), glibc's
own algorithm (fdlibm's tanhf via expm1f) on 8 lanes, equal to glibc 2.36's tanhf for all
2^32 inputs (``tests/fmu_build/test_reservoir_encoder.py``, its slow test), about 6x faster than the scalar calls. The
library checks that equality against the libm it runs with when it is loaded (edge cases
and a sample of [-25, 25], about 1 ms): where the libm's tanhf differs (a newer glibc with
CORE-MATH's correctly rounded tanhf), the AVX2 path calls the scalar tanhf lane by lane and
still equals the portable build, at the old speed.

Without a compiler, off x86-64 Linux, on a non-CPU JAX backend, or with
``COGMECH_NATIVE_RESERVOIR=0``, ``available()`` is False and the pipeline uses XLA's dense
recurrence (``agent/reservoir.py``), slower but the same to float32 rounding.
"""

from __future__ import annotations

import ctypes
import os
import platform
import shutil
import subprocess
import warnings
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import cast

import jax
import numpy as np

from agent.compilation_cache import compiled_library, switched_off
from agent.device_arrays import to_device

SOURCE = Path(__file__).with_name("esn_kernel.cc")
# what SOURCE includes besides the system's: the controller FMU's 8-lane tanhf, one code for both
RUNTIME = Path(__file__).resolve().parents[1] / "fmu_build" / "runtime"
HEADERS = (RUNTIME / "tanhf_avx2.h",)
TARGET = "cogmech_esn_features"
SLICE = 16  # rows per slice, as in esn_kernel.cc; the columns per group are the build's (group_columns)
# -march=native: the AVX-512 path (table lookups of h in registers) where the CPU has it, else
# the AVX2 path (the portable loops in 8-lane registers, the portable build's bits)
FLAGS = ("-O3", "-march=native", "-std=c++17", "-shared", "-fPIC", "-w")
PORTABLE = ("-DCOGMECH_PORTABLE",)  # plain C++ loops, no libmvec: the fallback build

_state: dict[str, object] = {}  # what this process found: "available" (bool), "library", "reason"


@partial(
    jax.tree_util.register_dataclass,
    data_fields=["input_weights_t", "values", "lanes", "offsets"],
    meta_fields=["neurons"],
)
@dataclass(frozen=True)
class PackedReservoir:
    """Every seed's W_i and W_r in the kernel's layout (arrays lead with the batch axis).

    ``input_weights_t`` (B, N_s, N_p) f32, ``values`` (B, T, 16) f32, ``lanes`` (B, T, 16) u8 (a
    byte per row, groups of 32) or (B, T, 8) u8 (3 bits per row, groups of 8: esn_kernel.cc),
    ``offsets`` (B, S G + 1) int32; ``neurons`` N is static.
    """

    input_weights_t: object
    values: object
    lanes: object
    offsets: object
    neurons: int


def group_columns() -> int:
    """Columns per group of the loaded kernel: 32 on AVX-512 (a two-register permute), else 8 (one)."""
    if not available():
        return 32
    columns = cast(ctypes.CDLL, _state["library"]).CogmechEsnGroupColumns
    columns.restype = ctypes.c_int64
    return int(columns())


def pack(input_weights: np.ndarray, recurrent_weights: np.ndarray, group: int | None = None) -> PackedReservoir:
    """W_i ``(B, N, N_s)`` and W_r ``(B, N, N)`` in the kernel's layout, as NumPy arrays: ``group``
    columns per group, the loaded kernel's unless given (a kernel refuses offsets of another width)."""
    group = group or group_columns()
    batch, neurons, sensors = input_weights.shape
    if recurrent_weights.shape != (batch, neurons, neurons):
        raise ValueError(
            f"esn_kernel.pack: expected W_r ({batch}, {neurons}, {neurons}) for W_i {input_weights.shape}, "
            f"got {recurrent_weights.shape}"
        )
    padded, groups = SLICE * -(-neurons // SLICE), -(-neurons // group)
    slices = padded // SLICE
    square = np.zeros((batch, padded, group * groups), np.float32)
    square[:, :neurons, :neurons] = recurrent_weights
    blocks = square.reshape(batch, slices, SLICE, groups, group)  # seed, slice, row, group, column
    nonzero = blocks != 0.0
    widths = nonzero.sum(axis=-1).max(axis=2)  # (B, slices, groups): slots per block
    offsets = np.zeros((batch, slices * groups + 1), np.int32)
    offsets[:, 1:] = np.cumsum(widths.reshape(batch, -1), axis=1)
    rank = np.cumsum(nonzero, axis=-1) - 1  # a nonzero's slot within its block
    b, s, r, g, c = np.nonzero(nonzero)
    slot = offsets[b, s * groups + g] + rank[b, s, r, g, c]
    values = np.zeros((batch, int(offsets[:, -1].max()), SLICE), np.float32)
    lanes = np.zeros(values.shape, np.uint8)
    values[b, slot, r] = blocks[b, s, r, g, c]
    lanes[b, slot, r] = c
    if group == 8:  # 3 bits per row in two little-endian 32-bit words, the group in their top bytes (esn_kernel.cc)
        if groups > 1 << 16:
            raise ValueError(f"esn_kernel.pack: {neurons} neurons make {groups} groups, more than 65536")
        shifts = np.uint32(3) * (np.arange(SLICE, dtype=np.uint32) % np.uint32(8))
        words = (lanes.astype(np.uint32) << shifts).reshape(batch, -1, 2, 8).sum(axis=-1, dtype=np.uint32)
        slot_group = np.zeros(words.shape[:2], np.uint32)
        for seed in range(batch):  # block (s, g) holds slots offsets[s G + g] .. offsets[s G + g + 1] - 1
            slot_group[seed, : offsets[seed, -1]] = np.repeat(np.arange(slices * groups) % groups, widths[seed].ravel())
        words[..., 0] |= (slot_group & np.uint32(0xFF)) << np.uint32(24)
        words[..., 1] |= (slot_group >> np.uint32(8)) << np.uint32(24)
        lanes = words.astype("<u4").view(np.uint8).reshape(batch, -1, 8)
    input_t = np.zeros((batch, sensors, padded), np.float32)
    input_t[:, :, :neurons] = np.swapaxes(input_weights, 1, 2)
    return PackedReservoir(input_t, values, lanes, offsets, neurons)


def on_device(packed: PackedReservoir) -> PackedReservoir:
    return PackedReservoir(
        to_device(packed.input_weights_t),
        to_device(packed.values),
        to_device(packed.lanes),
        to_device(packed.offsets),
        packed.neurons,
    )


def features(windows, packed: PackedReservoir):
    """Features ``(B, W, N)`` of standardised windows ``(B, W, N_l, N_s)`` f32, inside or outside jit."""
    import jax.numpy as jnp

    result = jax.ShapeDtypeStruct(windows.shape[:2] + (packed.neurons,), jnp.float32)
    call = jax.ffi.ffi_call(TARGET, result, vmap_method="sequential")
    return call(windows, packed.input_weights_t, packed.values, packed.lanes, packed.offsets)


def available() -> bool:
    """Whether the kernel is built, loaded and registered with XLA in this process (decided once)."""
    if "available" not in _state:
        _state["available"] = False
        reason = _unavailable_reason()
        if reason is None:
            try:
                _register(_load())
                _state["available"] = True
            except (OSError, subprocess.SubprocessError) as error:
                reason = f"it did not build or load: {error}"
        if reason is not None:
            _state["reason"] = reason
            if not switched_off("COGMECH_NATIVE_RESERVOIR"):
                warnings.warn(
                    f"agent: the native reservoir kernel is not used ({reason}); the reservoir runs as "
                    "XLA's dense recurrence, the same features to float32 rounding, several times slower",
                    RuntimeWarning,
                    stacklevel=2,
                )
    return bool(_state["available"])


def tanh() -> str:
    """The loaded kernel's tanh: "libmvec" (AVX-512), "avx2" (``tanhf_avx2.h``, equal to this
    libm's tanhf) or "libm" (the scalar tanhf lane by lane); "" when the kernel is not available."""
    if not available():
        return ""
    library = _state["library"]
    assert isinstance(library, ctypes.CDLL)
    function = library.CogmechEsnTanh
    function.restype = ctypes.c_char_p
    return function().decode()


def _unavailable_reason() -> str | None:
    if switched_off("COGMECH_NATIVE_RESERVOIR"):
        return "COGMECH_NATIVE_RESERVOIR is off"
    if platform.system() != "Linux" or platform.machine() not in ("x86_64", "AMD64"):
        return f"built for x86-64 Linux only, this is {platform.system()} {platform.machine()}"
    if jax.default_backend() != "cpu":
        return f"JAX runs on {jax.default_backend()}, the kernel on the CPU"
    if compiler() is None:
        return "no C++ compiler: set CXX or install g++"
    return None


def compiler() -> str | None:
    """The C++ compiler the kernel is built with: $CXX, else g++, else c++ (None without one)."""
    return shutil.which(os.environ.get("CXX", "g++")) or shutil.which("c++")


def cpu_flags() -> str:
    """The CPU's feature flags (/proc/cpuinfo's `flags` line): part of the build's cache key."""
    try:
        with open("/proc/cpuinfo") as info:
            return next((line for line in info if line.startswith("flags")), "")
    except OSError:
        return platform.processor()


def build(portable: bool = False) -> Path:
    """The kernel's build for this source, CPU, jaxlib and flavour, compiled unless it exists.
    Raises CalledProcessError with g++'s message."""
    import jaxlib

    flags = FLAGS + PORTABLE if portable else FLAGS
    libraries = ["-lm"] if portable else ["-lmvec", "-lm"]
    program = compiler() or "g++"

    def command(output: Path) -> list[str]:
        includes = [f"-I{jax.ffi.include_dir()}", f"-I{RUNTIME}"]
        return [program, *flags, *includes, str(SOURCE), "-o", str(output), *libraries]

    source = b"".join(path.read_bytes() for path in (SOURCE, *HEADERS))
    key = (source, " ".join(flags).encode(), f"{jaxlib.__version__} {cpu_flags()}".encode())
    return compiled_library(f"esn_kernel-{'portable' if portable else 'native'}", command, key)


def _load() -> ctypes.CDLL:
    try:
        return ctypes.CDLL(str(build(portable=False)))
    except (OSError, subprocess.SubprocessError):
        # no AVX-512 libmvec (another libc, an older glibc): the plain loops still beat XLA's dense product
        return ctypes.CDLL(str(build(portable=True)))


def _register(library: ctypes.CDLL) -> None:
    jax.ffi.register_ffi_target(TARGET, jax.ffi.pycapsule(library.CogmechEsnFeatures), platform="cpu")
    _state["library"] = library  # keeps the handler's code mapped for the process's lifetime
