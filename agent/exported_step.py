"""The window pipeline kept on disk as an exported module, so that a repeated run does not trace it.

JAX's persistent compilation cache (``agent/compilation_cache.py``) saves the compilation of
``window_pipeline.window_step``, but every process still traces it first: pymdp's inference,
the EFE of every policy and the learning for the batch, about 0.9 s of CPU in each run and
each sweep task. ``WindowStep`` exports the traced function once (``jax.export``), writes it
under ``<cache>/pipelines/``, and in later processes reads it back and calls it (0.2 s,
its compilation a hit in JAX's cache). The exported module is the same program: the
results are those of ``window_step`` bit for bit (``tests/agent/test_exported_step.py``).

A file is named by everything that shapes the traced program: the agent package's source,
the versions of JAX, jaxlib, pymdp and equinox, the pipeline's static configuration, and the
structure, shapes and dtypes of the arguments. ``COGMECH_EXPORT_CACHE=0`` turns it off (and
so does a missing ``flatbuffers``, which JAX's serialisation needs); a file that does not
read back is replaced.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from importlib import metadata
from pathlib import Path

import jax

from agent import esn_kernel
from agent.compilation_cache import cache_directory, switched_off, write_entry
from agent.window_pipeline import Carry, WindowOutputs, window_step

PACKAGE = Path(__file__).resolve().parent
_DISTRIBUTIONS = ("jax", "jaxlib", "inferactively-pymdp", "equinox")


def available() -> bool:
    """Whether exported pipelines are used in this process."""
    if switched_off("COGMECH_EXPORT_CACHE"):
        return False
    try:
        import flatbuffers  # noqa: F401  (jax.export's serialisation imports it)
    except ImportError:
        return False
    return True


class WindowStep:
    """``window_step`` for one static configuration, through an exported module where available.

    One module per argument signature: model reduction changes the arrays' shapes mid-run.
    """

    def __init__(self, config):
        self.config = config
        self._calls: dict[tuple, Callable | None] = {}  # signature -> the module's jitted call, or None (plain jit)
        # the agent, encoder and level map change only when the agent is rebuilt (model
        # reduction): their leaves are kept, flattening pymdp's agent costs 0.1 ms a window
        self._constants: tuple = ()  # (agent, encoder, level_map, their leaves, their signature)

    def __call__(self, carry: Carry, agent, encoder, level_map, inputs) -> tuple[Carry, WindowOutputs]:
        constant_leaves, constant_signature = self._flat_constants(agent, encoder, level_map)
        carry_leaves, carry_structure = jax.tree_util.tree_flatten(carry)
        input_leaves, input_structure = jax.tree_util.tree_flatten(inputs)
        signature = (carry_structure, _shapes(carry_leaves), constant_signature, input_structure, _shapes(input_leaves))
        if signature not in self._calls:
            self._calls[signature] = None
            if available():
                leaves, structure = jax.tree_util.tree_flatten((carry, agent, encoder, level_map, inputs))
                self._calls[signature] = self._load_or_export(leaves, structure)
        call = self._calls[signature]
        if call is None:
            return window_step(carry, agent, encoder, level_map, inputs, config=self.config)
        # the order of tree_flatten((carry, agent, encoder, level_map, inputs)), as exported
        out = call(*carry_leaves, *constant_leaves, *input_leaves)
        n = len(carry_leaves)  # the carry comes first, out as in
        return jax.tree_util.tree_unflatten(carry_structure, out[:n]), WindowOutputs(*out[n:])

    def _flat_constants(self, agent, encoder, level_map) -> tuple[list, tuple]:
        kept = self._constants
        if not (kept and kept[0] is agent and kept[1] is encoder and kept[2] is level_map):
            leaves, structure = jax.tree_util.tree_flatten((agent, encoder, level_map))
            kept = self._constants = (agent, encoder, level_map, leaves, (structure, _shapes(leaves)))
        return kept[3], kept[4]

    def _load_or_export(self, leaves, structure):
        path = self._path(leaves, structure)
        try:
            exported = jax.export.deserialize(bytearray(path.read_bytes()))
        except Exception:  # absent, half-written by a killed process, from another version: export again
            exported = self._export(leaves, structure)
            if exported is None:
                return None
            write_entry(path, bytes(exported.serialize()))
        return jax.jit(exported.call)

    def _export(self, leaves, structure):
        config = self.config
        carry_structure = jax.tree_util.tree_structure(jax.tree_util.tree_unflatten(structure, leaves)[0])

        def flat(*leaves):
            carry, outputs = window_step.__wrapped__(*jax.tree_util.tree_unflatten(structure, leaves), config=config)
            if jax.tree_util.tree_structure(carry) != carry_structure:
                raise ValueError("window_step: the carry it returns is not shaped as the one it received")
            return [*jax.tree_util.tree_leaves(carry), *outputs]

        checks = [jax.export.DisabledSafetyCheck.custom_call(esn_kernel.TARGET)]
        try:
            return jax.export.export(jax.jit(flat), disabled_checks=checks)(*leaves)
        except Exception:  # a program export cannot hold: trace in every process, as without this cache
            return None

    def _path(self, leaves, structure) -> Path:
        key = hashlib.sha256()
        for source in sorted(PACKAGE.glob("*.py")) + [esn_kernel.SOURCE]:
            key.update(source.read_bytes())
        for name in _DISTRIBUTIONS:
            try:
                key.update(f"{name} {metadata.version(name)}".encode())
            except metadata.PackageNotFoundError:
                key.update(f"{name} -".encode())
        key.update(repr(self.config).encode())
        key.update(str(structure).encode())
        for leaf in leaves:
            key.update(f"{getattr(leaf, 'shape', ())} {getattr(leaf, 'dtype', type(leaf))}".encode())
        return cache_directory() / "pipelines" / f"window_step-{key.hexdigest()[:32]}.jaxexport"


def _shapes(leaves: list) -> tuple:
    # dtypes as objects: str(dtype) would cost 0.3 ms per window
    return tuple((getattr(x, "shape", ()), getattr(x, "dtype", None)) for x in leaves)
