"""CasADi functions evaluated on numpy buffers."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from emato_sumo.planning.solver.buffered import BoundFunction, is_interrupt


def affine() -> ca.Function:
    """(x, y) -> (2 x + y, x y) for 3-vectors x, y."""
    x, y = ca.SX.sym("x", 3), ca.SX.sym("y", 3)
    return ca.Function("affine", [x, y], [2 * x + y, x * y])


def test_a_bound_function_reads_and_writes_its_buffers_in_place() -> None:
    shared = np.array([1.0, 2.0, 3.0])
    bound = BoundFunction(affine(), {1: shared})
    assert bound.inputs[1] is shared
    bound.inputs[0][:] = [0.5, -1.0, 4.0]
    first, second = bound()
    np.testing.assert_array_equal(first, [2.0, 0.0, 11.0])
    np.testing.assert_array_equal(second, [0.5, -2.0, 12.0])
    shared[:] = 0.0  # read in place at the next call
    assert bound()[0] is first and np.array_equal(first, [1.0, -2.0, 8.0])


def test_one_functions_output_is_anothers_input() -> None:
    producer = BoundFunction(affine())
    consumer = BoundFunction(affine(), {0: producer.outputs[0], 1: producer.outputs[1]})
    producer.inputs[0][:], producer.inputs[1][:] = 1.0, 2.0
    producer()
    np.testing.assert_array_equal(consumer()[0], 2 * 4.0 + 2.0)


def test_an_output_that_is_also_an_input_is_refused() -> None:
    buffer = np.zeros(3)
    with pytest.raises(ValueError, match="affine: an output buffer is also one of its inputs"):
        BoundFunction(affine(), {0: buffer}, {1: buffer})


@pytest.mark.parametrize("bad", [np.zeros(3, dtype=np.float32), np.zeros(6)[::2]])
def test_buffers_must_be_contiguous_float64(bad: np.ndarray) -> None:
    with pytest.raises(ValueError, match="contiguous float64"):
        BoundFunction(affine(), {0: bad})


def test_casadis_forms_of_an_interrupt_are_recognised() -> None:
    assert is_interrupt(RuntimeError("Error in Function::call for 'q' [Qrqp]:\nKeyboardInterrupt"))
    caused = SystemError("<built-in function _function_buffer_eval> returned a result with an exception set")
    caused.__cause__ = KeyboardInterrupt()
    assert is_interrupt(caused)
    assert not is_interrupt(RuntimeError("Error in Function::call for 'f': NaN detected"))
    assert not is_interrupt(SystemError("something else"))
