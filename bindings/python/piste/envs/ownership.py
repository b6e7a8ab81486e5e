"""An env belongs to the thread that made it. The native engine is single-threaded by design (its
buffers are handed out as zero-copy views); pyo3 enforces that with a Rust panic, which Python sees
as a `PanicException` that `except Exception` does not catch. `thread_bound` checks first and raises
a `ThreadError` (a PisteError) naming both threads instead."""

from __future__ import annotations

import functools
import threading
from collections.abc import Callable
from typing import Any, TypeVar

from piste.errors import PisteError

T = TypeVar("T")

# Methods a second thread may call: reading plain Python attributes, and the finaliser.
_FREE = frozenset(
    {
        "__init__",
        "__del__",
        "__repr__",
        "__getattr__",
        "__getattribute__",
        "__setattr__",
        "__init_subclass__",
        "__class_getitem__",
        "__new__",
    }
)


class ThreadError(PisteError, RuntimeError):
    """An env (or arena) used from a thread other than the one that made it."""


def _owner_check(name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    @functools.wraps(fn)
    def checked(self: Any, *args: Any, **kwargs: Any) -> Any:
        owner = self.__dict__.get("_piste_owner")
        if owner is not None and owner != threading.get_ident():
            raise ThreadError(
                f"{type(self).__name__}.{name}() was called from thread {threading.current_thread().name!r}, "
                f"but this {type(self).__name__} belongs to the thread that made it "
                f"(id {owner}); make one per thread, or call it from that thread only"
            )
        return fn(self, *args, **kwargs)

    return checked


def thread_bound(cls: type[T]) -> type[T]:
    """Marks instances of `cls` with the thread that makes them; every public method (and property)
    defined on `cls` then refuses other threads with a ThreadError."""
    init = cls.__init__

    @functools.wraps(init)
    def __init__(self: Any, *args: Any, **kwargs: Any) -> None:
        self.__dict__.setdefault("_piste_owner", threading.get_ident())
        init(self, *args, **kwargs)

    cls.__init__ = __init__  # type: ignore[method-assign]
    for name, value in list(vars(cls).items()):
        if name in _FREE or (name.startswith("_") and not (name.startswith("__") and name.endswith("__"))):
            continue
        if isinstance(value, property):
            setattr(
                cls,
                name,
                property(
                    _owner_check(name, value.fget) if value.fget else None,
                    _owner_check(name, value.fset) if value.fset else None,
                    value.fdel,
                    value.__doc__,
                ),
            )
        elif callable(value) and not isinstance(value, (staticmethod, classmethod, type)):
            setattr(cls, name, _owner_check(name, value))
    return cls
