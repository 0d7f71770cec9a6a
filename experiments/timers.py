"""One timer for the speed experiments: wrap a function so that its wall seconds add up."""

from __future__ import annotations

import time
from collections.abc import Callable, MutableMapping
from typing import Any


def timed(spent: MutableMapping[str, float], part: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    """``fn`` that adds the wall seconds (``time.perf_counter``) of every call to ``spent[part]``,
    returning or raising what ``fn`` does. About 0.3 us a call."""

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        started = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            spent[part] = spent.get(part, 0.0) + time.perf_counter() - started

    return wrapper
