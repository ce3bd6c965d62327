"""Evaluating CasADi Functions on numpy arrays without conversions.

Calling a Function from Python converts every argument to a DM and every result back,
element by element, and an argument narrower than a mapped input (one p for n samples)
is first replicated as a sparse DM: for the loop's Functions that costs several times
the arithmetic (measured: 4-5 us per sample of ``signals.map(2000)`` with p broadcast,
against 0.5-2 us of evaluation). Here instead:

* :class:`Buffered` evaluates through :meth:`casadi.Function.buffer`, which reads and
  writes numpy memory in place (CasADi's column-major ``rows x cols`` matrix is a
  C-ordered numpy array of shape ``(cols, rows)``);
* :class:`Bound` is a Function with some inputs (p) fixed, called on the rest (t, X)
  with the least Python per call: an ODE solver's right-hand side;
* :class:`SampleMap` evaluates ``f(t, X, p)`` at many samples, in blocks of a map whose
  p input is shared (``reduce_in``), not replicated.

The results are the Function's own, bit for bit.
"""

from __future__ import annotations

import threading
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np


def _dense(fn: ca.Function) -> ca.Function:
    """``fn`` with every input and output dense (a buffer holds the nonzeros only)."""
    if all(fn.nnz_in(i) == fn.numel_in(i) for i in range(fn.n_in())) and all(
        fn.nnz_out(i) == fn.numel_out(i) for i in range(fn.n_out())
    ):
        return fn
    ins = [ca.MX.sym(fn.name_in(i), fn.size_in(i)) for i in range(fn.n_in())]
    outs = fn.call(ins)
    return ca.Function(fn.name() + "_dense", ins, [ca.densify(o) for o in outs], fn.name_in(), fn.name_out())


def _shape(rows: int, cols: int) -> tuple[int, ...]:
    return (rows,) if cols == 1 else (cols, rows)


class Buffered:
    """A Function called on numpy arrays in place.

    ``f(*args)`` takes one array per input chosen at construction (default all; anything
    numpy reads as float64 with the input's number of entries, in CasADi's column-major
    order; inputs not chosen are zero) and returns fresh numpy
    arrays for the outputs chosen at construction (default all), shaped ``(rows,)`` for a
    column and ``(cols, rows)`` otherwise. Outputs not chosen stay unset, so they are not
    computed (an integrator's adjoint outputs, for one). An evaluation that fails (a
    failing integrator) raises RuntimeError, as a normal call does; ``stats()`` are those
    of the last evaluation. One buffer serves one call at a time: calls from several
    threads take turns (a lock), so a Buffered may be shared.

    Parameters
    ----------
    fn : casadi.Function
        The Function (made dense: sparse inputs and outputs are densified).
    inputs : list of int, optional
        The inputs the call takes, in order (default all).
    outputs : list of int, optional
        The outputs the call computes and returns (default all).
    """

    def __init__(self, fn: ca.Function, inputs: list[int] | None = None, outputs: list[int] | None = None):
        self.fn = _dense(fn)
        self.buffer, self.trigger = self.fn.buffer()
        self._inputs = list(range(self.fn.n_in())) if inputs is None else list(inputs)
        self._outputs = list(range(self.fn.n_out())) if outputs is None else list(outputs)
        self._shapes = [_shape(*self.fn.size_out(j)) for j in self._outputs]
        self._keep: list[np.ndarray] = []
        self._lock = threading.Lock()

    def __call__(self, *args: Any) -> list[np.ndarray]:
        """Evaluate on the given arrays, one per chosen input.

        Parameters
        ----------
        *args : array_like
            One array per input chosen at construction, each with that input's number of entries.

        Returns
        -------
        list of numpy.ndarray
            One fresh array per chosen output.

        Raises
        ------
        ValueError
            If an input has the wrong number of entries.
        RuntimeError
            If the evaluation fails (a failing integrator).
        """
        with self._lock:
            return self._call(args)

    def _call(self, args) -> list[np.ndarray]:
        keep = []
        for i, a in zip(self._inputs, args, strict=True):
            arr = np.ascontiguousarray(a, dtype=float).reshape(-1)
            if arr.size != self.fn.numel_in(i):
                raise ValueError(
                    f"{self.fn.name()}: input {self.fn.name_in(i)} has {arr.size} entries, "
                    f"expected {self.fn.numel_in(i)}"
                )
            # casadi's stubs ask for a size, which the binding takes from the buffer; numpy's ndarray is a Buffer
            self.buffer.set_arg(i, memoryview(arr))  # type: ignore[call-arg, arg-type]
            keep.append(arr)
        res = []
        for j, shape in zip(self._outputs, self._shapes):
            out = np.empty(shape)
            self.buffer.set_res(j, memoryview(out.reshape(-1)))  # type: ignore[call-arg, arg-type]  # as set_arg
            res.append(out)
        self._keep = keep  # the buffer holds raw pointers: keep the inputs alive while it may read them
        self.trigger()
        return res

    def call_with_stats(self, *args: Any) -> tuple[list[np.ndarray] | None, dict[str, Any], Exception | None]:
        """Evaluate and read the evaluation's statistics in one turn of the lock.

        An integrator's step counts then belong to the call that made them, even when several
        threads share the Buffered.

        Parameters
        ----------
        *args : array_like
            As for a call.

        Returns
        -------
        results : list of numpy.ndarray or None
            The outputs, or None when the evaluation failed.
        stats : dict
            The evaluation's statistics (CasADi's ``stats()``; empty if it stopped before they were set up).
        error : Exception or None
            The RuntimeError of a failed evaluation, else None.
        """
        with self._lock:
            try:
                res, error = self._call(args), None
            except RuntimeError as exc:
                res, error = None, exc
            try:
                stats = self.buffer.stats()
            except RuntimeError:  # stopped before CasADi set up its statistics
                stats = {}
            return res, stats, error


class Bound:
    """A Function with some inputs bound to fixed arrays, called on the others with the least Python per call.

    What a right-hand side handed to an ODE solver needs: p is set into the buffer once, the
    outputs are written into arrays set up once, and a call only points the buffer at its
    arguments (a scalar input, such as t, is copied into a held one-entry array) and
    triggers the evaluation; it returns copies of the outputs (the solver may keep them).
    Measured on the 54-state loop compiled: 2-4 us per call against 12-15 us through
    :class:`Buffered` and 55-65 us for a plain call. Not for several threads at once (no lock).

    Parameters
    ----------
    fn : casadi.Function
        The Function (made dense).
    fixed : dict of int to array_like
        Input index -> its value for every call (copied).
    outputs : list of int, optional
        The outputs returned (default all).
    """

    def __init__(self, fn: ca.Function, fixed: dict[int, Any], outputs: list[int] | None = None):
        self.fn = _dense(fn)
        self.buffer, self.trigger = self.fn.buffer()
        self._held: list[np.ndarray] = []
        for i, value in fixed.items():
            arr = np.array(value, dtype=float).reshape(-1)
            if arr.size != self.fn.numel_in(i):
                raise ValueError(f"{self.fn.name()}: input {self.fn.name_in(i)} has {arr.size} entries")
            self.buffer.set_arg(i, memoryview(arr))  # type: ignore[call-arg, arg-type]  # as in Buffered
            self._held.append(arr)
        self._free = [i for i in range(self.fn.n_in()) if i not in fixed]
        self._sizes = [self.fn.numel_in(i) for i in self._free]
        # a one-entry input is copied into its own held array (no array made per call)
        self._scalars = {i: np.zeros(1) for i, n in zip(self._free, self._sizes) if n == 1}
        for i, arr in self._scalars.items():
            self.buffer.set_arg(i, memoryview(arr))  # type: ignore[call-arg, arg-type]
        outs = list(range(self.fn.n_out())) if outputs is None else list(outputs)
        self._res = [np.empty(_shape(*self.fn.size_out(j))) for j in outs]
        for j, r in zip(outs, self._res):
            self.buffer.set_res(j, memoryview(r.reshape(-1)))  # type: ignore[call-arg, arg-type]

    def __call__(self, *args: Any) -> list[np.ndarray]:
        """Evaluate on the free inputs, in order.

        Parameters
        ----------
        *args : array_like
            One value per input not bound, each with that input's number of entries.

        Returns
        -------
        list of numpy.ndarray
            A copy of each output, shaped as :class:`Buffered`'s.

        Raises
        ------
        ValueError
            If an input has the wrong number of entries.
        """
        keep = []
        for i, n, a in zip(self._free, self._sizes, args, strict=True):
            if n == 1:
                self._scalars[i][0] = a
                continue
            arr = np.ascontiguousarray(a, dtype=float)
            if arr.size != n:
                raise ValueError(f"{self.fn.name()}: input {self.fn.name_in(i)} has {arr.size} entries, expected {n}")
            self.buffer.set_arg(i, memoryview(arr.reshape(-1)))  # type: ignore[call-arg, arg-type]
            keep.append(arr)  # alive until the evaluation below has read it
        self.trigger()
        return [r.copy() for r in self._res]


@lru_cache(maxsize=256)
def _block_map(fn: ca.Function, n: int, shared: tuple[int, ...]) -> Buffered:
    return Buffered(fn.map(f"{fn.name()}_map{n}", "serial", n, list(shared), []))


class SampleMap:
    """``fn(t, X, p)`` at n samples: t (n,), X (n, n_x) and one p (the inputs in ``shared``).

    Evaluated in blocks of ``block`` samples by a map built once per block size (building
    a map of 20 000 samples costs more than evaluating it). Returns one array per output,
    shaped (n,) or (n, rows).

    Parameters
    ----------
    fn : casadi.Function
        The Function evaluated at each sample.
    shared : tuple of int
        The inputs that are the same for every sample (default ``(2,)``: p).
    block : int
        Samples per map evaluation.
    """

    def __init__(self, fn: ca.Function, shared: tuple[int, ...] = (2,), block: int = 2000):
        self.fn, self.shared, self.block = fn, tuple(shared), block

    def __call__(self, *args: Any) -> list[np.ndarray]:
        """Evaluate at every sample.

        Parameters
        ----------
        *args : array_like
            One argument per input of ``fn``: n rows for a per-sample input, the value itself for
            a shared one.

        Returns
        -------
        list of numpy.ndarray
            One array per output, shaped (n,) or (n, rows).
        """
        per_sample = [i for i in range(self.fn.n_in()) if i not in self.shared]
        n = len(args[per_sample[0]])
        parts: list[list[np.ndarray]] = [[] for _ in range(self.fn.n_out())]
        for start in range(0, n, self.block):
            m = min(self.block, n - start)
            f = _block_map(self.fn, m, self.shared)
            block_args = [a if i in self.shared else np.asarray(a)[start : start + m] for i, a in enumerate(args)]
            for k, value in enumerate(f(*block_args)):
                parts[k].append(value.reshape(m, -1))
        out = []
        for k, chunks in enumerate(parts):
            rows = self.fn.size1_out(k)
            arr = np.concatenate(chunks) if chunks else np.zeros((0, rows))
            out.append(arr[:, 0] if rows == 1 else arr)
        return out
