"""CasADi functions evaluated on numpy buffers.

Calling a CasADi function from Python converts every argument and result between numpy and
CasADi matrices, about ten microseconds per argument; a function bound to numpy buffers
reads and writes the arrays in place and costs about a microsecond per call.

Interrupts: a SIGINT (Ctrl-C) that lands inside a CasADi evaluation reaches Python in one of
three forms, depending on where it lands: a plain ``KeyboardInterrupt`` (CasADi's virtual
machine, compiled code: the signal is handled when the call returns), a ``RuntimeError``
whose message ends in ``KeyboardInterrupt`` (``qrqp``, which checks for signals and turns the
interrupt into an error), or a ``SystemError`` caused by a ``KeyboardInterrupt`` (IPOPT, whose
callbacks check for signals and stop the solve). Every evaluation here raises all three as
``KeyboardInterrupt``, so an interrupt never reads as a solver failure.
"""

from __future__ import annotations

import casadi as ca
import numpy as np


class BoundFunction:
    """A CasADi function evaluated on numpy buffers: ``inputs[i]`` and ``outputs[i]`` are the
    arrays it reads and writes. An input may be shared with other functions; so may an output
    (another function's input, which this one then fills), but never one of its own inputs."""

    def __init__(self, function: ca.Function, shared_inputs: dict[int, np.ndarray] | None = None,
                 shared_outputs: dict[int, np.ndarray] | None = None):
        inputs, outputs = shared_inputs or {}, shared_outputs or {}
        self._buffer, self._evaluate = function.buffer()
        self.name = function.name()
        self.inputs = [inputs.get(i, np.zeros(function.nnz_in(i))) for i in range(function.n_in())]
        self.outputs = [outputs.get(i, np.zeros(function.nnz_out(i))) for i in range(function.n_out())]
        for array in (*self.inputs, *self.outputs):
            if array.dtype != np.float64 or not array.flags.c_contiguous:
                raise ValueError(f"{self.name}: buffers must be contiguous float64 arrays")
        if any(out is inp for out in self.outputs for inp in self.inputs):
            raise ValueError(f"{self.name}: an output buffer is also one of its inputs")
        for i, array in enumerate(self.inputs):
            self._buffer.set_arg(i, memoryview(array))
        for i, array in enumerate(self.outputs):
            self._buffer.set_res(i, memoryview(array))

    def stats(self) -> dict:
        """The function's statistics of the last evaluation (a solver's ``success``, ...)."""
        return self._buffer.stats()

    def __call__(self) -> list[np.ndarray]:
        """Evaluate; the outputs are the buffers, overwritten by the next call."""
        try:
            self._evaluate()
        except (RuntimeError, SystemError) as exc:
            if is_interrupt(exc):
                raise KeyboardInterrupt(f"interrupted in {self.name}") from exc
            raise
        if self._buffer.ret() != 0:
            raise RuntimeError(f"{self.name} returned {self._buffer.ret()}")
        return self.outputs


def is_interrupt(exc: BaseException) -> bool:
    """True when CasADi raised ``exc`` for a SIGINT (see the module docstring)."""
    return isinstance(exc.__cause__, KeyboardInterrupt) or str(exc).rstrip().endswith("KeyboardInterrupt")
