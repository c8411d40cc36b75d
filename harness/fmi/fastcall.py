"""Compiled loops of FMI calls: the derivatives at many states, or the directional derivatives
of a whole Jacobian, in one call from Python (fmu_src/fastcall/fastcall.c).

Through fmpy each FMI call costs 10-40 us of Python, and a finite-difference Jacobian of an
80-state FMU makes 81 pairs of them. `CompiledCalls` hands the FMU's own fmi2 functions (in
the binary that fmpy loaded) and its component to the library, whose loops make the calls
from C. Each loop is announced once to the FMU's log and to the call hook, by the FMI function
that evaluates the model (fmi2GetDerivatives, fmi2GetDirectionalDerivative); a failed call
inside it becomes the same FmiCallError, with the FMU's log, as when Python makes the call.

The library, libfmubif_fastcall.so, is the file named by FMUBIF_FASTCALL_LIB if that is set;
else the one in the package (harness/native/, where `pip install` puts it); else the one in the
CMake build folder of the source checkout holding this module (build/wheel/fastcall/, for
running from the source tree). Without it, the FMU is called from Python (`unavailable()` says
why, and it is logged once).
"""
from __future__ import annotations

import functools
import logging
import os
from ctypes import CDLL, POINTER, Structure, byref, c_int, c_size_t, c_void_p
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from .fmu import FmuModel

Array = np.ndarray
ENV = "FMUBIF_FASTCALL_LIB"
LIBRARY = "libfmubif_fastcall.so"
_PACKAGE = Path(__file__).resolve().parents[1]  # harness/, where `pip install` puts native/
# fastcall.c's enum of why a loop stopped: the FMI function that failed, or non-finite derivatives
_FUNCTIONS = ("fmi2SetContinuousStates", "fmi2GetDerivatives", "fmi2GetDirectionalDerivative")
_SET_STATES, _NOT_FINITE = 0, len(_FUNCTIONS)
_LOG = logging.getLogger("harness.fastcall")


class _Stop(Structure):
    """fastcall.c's fc_stop: why a loop stopped, the failed call's status, and its point's index."""

    _fields_ = [("status", c_int), ("reason", c_int), ("index", c_size_t)]


def library_path() -> Path:
    """Where the library is looked for (the first that exists, unless FMUBIF_FASTCALL_LIB is set)."""
    if os.environ.get(ENV):
        return Path(os.environ[ENV])
    candidates = [_PACKAGE / "native" / LIBRARY,
                  _PACKAGE.parent / "build" / "wheel" / "fastcall" / LIBRARY]
    return next((p for p in candidates if p.exists()), candidates[0])


@functools.cache
def _load() -> tuple[Optional[CDLL], str]:
    """The library with its functions declared, or None and why not (logged once)."""
    path = library_path()
    try:
        lib = CDLL(str(path))
    except OSError as exc:
        why = f"cannot load {path} ({exc}); build and install the package to have it, or set {ENV}"
        _LOG.warning("compiled FMI loops unavailable, every FMI call is made from Python: %s", why)
        return None, why
    lib.fc_derivatives.argtypes = [c_void_p, c_void_p, c_void_p, c_size_t, c_size_t, c_void_p,
                                   c_void_p, c_void_p, c_size_t, POINTER(_Stop)]
    lib.fc_directional.argtypes = [c_void_p, c_void_p, c_void_p, c_size_t, c_void_p, c_size_t,
                                   c_void_p, POINTER(_Stop)]
    lib.fc_jacobians.argtypes = [c_void_p, c_void_p, c_void_p, c_size_t, c_size_t, c_void_p,
                                 c_void_p, c_size_t, c_void_p, c_size_t, c_void_p, POINTER(_Stop)]
    lib.fc_derivatives.restype = lib.fc_directional.restype = lib.fc_jacobians.restype = c_int
    return lib, ""


def unavailable() -> str:
    """Why the compiled loops cannot be used; '' when they can."""
    return _load()[1]


class CompiledCalls:
    """The compiled loops on one model's instance, checking that the derivatives of `rows`
    (indices in the state vector) are finite; they count their calls in model.counters."""

    def __init__(self, model: FmuModel, lib: CDLL, rows: Sequence[int]) -> None:
        self.model = model
        self._lib = lib
        self._set_states = model.fmi_function("fmi2SetContinuousStates")
        self._get_derivatives = model.fmi_function("fmi2GetDerivatives")
        self._directional = model.fmi_function("fmi2GetDirectionalDerivative")
        self._rows = np.asarray(rows, dtype=np.uintp)
        self._stop = _Stop()
        self._stop_ref = byref(self._stop)  # made once: each byref costs a little
        self._component: Optional[int] = None
        self._allocate(1)

    def _allocate(self, points: int) -> None:
        """Buffers for the states and derivatives of `points` points, kept with their addresses
        (taking an array's address costs microseconds, more than copying an 80-state vector)."""
        self._x = np.empty((points, self.model.n_states))
        self._dx = np.empty_like(self._x)
        self._buffers = (*(c_void_p(a.ctypes.data) for a in (self._x, self._dx, self._rows)),
                         c_size_t(self._rows.size), self._stop_ref)

    def derivatives(self, states: Array) -> tuple[Array, Optional[int]]:
        """The derivatives at each row of `states` (full state vectors) in one loop, and the
        index of the first row whose checked derivatives are not all finite (where the loop
        stopped), or None."""
        m = len(states)
        if m > len(self._x):
            self._allocate(m)
        self._x[:m] = states
        stop = self._stop
        stop.reason = -1

        args = self._derivative_arguments(m)

        def loop() -> Optional[tuple[str, int, str]]:
            if not self._lib.fc_derivatives(*args):
                self.model.counters.derivatives += m
                return None
            # every fmi2GetDerivatives made counts, a failed one too (as when called from Python)
            self.model.counters.derivatives += stop.index + (stop.reason != _SET_STATES)
            return None if stop.reason == _NOT_FINITE else _failure(stop, m, "state vector")

        self.model.run_compiled("fmi2GetDerivatives", loop)
        return self._dx[:m].copy(), (stop.index if stop.reason == _NOT_FINITE else None)

    def _derivative_arguments(self, m: int) -> tuple:
        """fc_derivatives' arguments for m points, all but m converted to ctypes once: ctypes
        converts each Python int on every call, a microsecond of a small FMU's call."""
        component = self.model.component
        if component != self._component:  # the first call (an instance keeps its component)
            self._component = component
            self._model_arguments = (c_void_p(self._set_states), c_void_p(self._get_derivatives),
                                     c_void_p(component), c_size_t(self.model.n_states))
        return (*self._model_arguments, c_size_t(m), *self._buffers)

    def directional(self, unknowns: Sequence[int], knowns: Sequence[int]) -> Array:
        """Row k: d(unknowns)/d(knowns[k]) (value references), one fmi2GetDirectionalDerivative
        with seed 1 per known, in one loop."""
        vu, vk = np.asarray(unknowns, dtype=np.uint32), np.asarray(knowns, dtype=np.uint32)
        out = np.empty((vk.size, vu.size))
        stop = self._stop

        def loop() -> Optional[tuple[str, int, str]]:
            failed = self._lib.fc_directional(self._directional, self.model.component, vu.ctypes.data, vu.size,
                                              vk.ctypes.data, vk.size, out.ctypes.data, self._stop_ref)
            self.model.counters.directional += stop.index + 1 if failed else vk.size
            return _failure(stop, vk.size, "seed") if failed else None

        self.model.run_compiled("fmi2GetDirectionalDerivative", loop)
        return out


    def jacobians(self, states: Array, unknowns: Sequence[int], knowns: Sequence[int]) -> Array:
        """[k, j]: d(unknowns)/d(knowns[j]) at the full state vector states[k] (value
        references), every point's states set and its seeds taken in one loop."""
        states = np.ascontiguousarray(states, dtype=float)
        m = len(states)
        vu, vk = np.asarray(unknowns, dtype=np.uint32), np.asarray(knowns, dtype=np.uint32)
        out = np.empty((m, vk.size, vu.size))
        stop, per_point = self._stop, vk.size + 1

        def loop() -> Optional[tuple[str, int, str]]:
            failed = self._lib.fc_jacobians(
                self._set_states, self._directional, self.model.component, self.model.n_states,
                m, states.ctypes.data, vu.ctypes.data, vu.size, vk.ctypes.data, vk.size,
                out.ctypes.data, self._stop_ref)
            if not failed:
                self.model.counters.directional += m * vk.size
                return None
            point, within = divmod(stop.index, per_point)
            self.model.counters.directional += point * vk.size + within  # the failed one too
            seed = f", seed {within} of {vk.size}" if within else ""
            return (_FUNCTIONS[stop.reason], stop.status,
                    f"point {point + 1} of {m}{seed} in one compiled loop (harness.fastcall)")

        self.model.run_compiled("fmi2GetDirectionalDerivative", loop)
        return out


def _failure(stop: _Stop, count: int, what: str) -> tuple[str, int, str]:
    where = f"{what} {stop.index + 1} of {count} in one compiled loop (harness.fastcall)" if count > 1 else ""
    return _FUNCTIONS[stop.reason], stop.status, where


def compiled_calls(model: FmuModel, rows: Sequence[int]) -> Optional[CompiledCalls]:
    """The compiled loops on `model` checking the derivatives of `rows`, or None without the
    library (see `unavailable`)."""
    lib = _load()[0]
    return None if lib is None else CompiledCalls(model, lib, rows)
