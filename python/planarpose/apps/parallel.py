"""Running work over a thread pool, in input order, with a progress bar.

OpenCV and the planarpose extension release the GIL, so threads use every core. Results come
back in input order (output files and CSV rows are then identical from run to run, whatever
the scheduling), with at most a bounded window of items in flight, so a long video is never
held in memory. An item's exception is returned with it, never raised: one bad item does not
stop the run.
"""

from __future__ import annotations

import os
import sys
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Callable, Iterable, Iterator, TypeVar

T = TypeVar("T")
R = TypeVar("R")

#: Upper bound of --workers: more threads than this only add contention.
MAX_WORKERS = 256


def default_workers() -> int:
    """One worker per core (at most 32)."""
    return max(1, min(32, os.cpu_count() or 1))


def progress_bar(total: int | None, desc: str, enabled: bool | None = None):
    """A tqdm bar on standard error (``enabled=None``: only when standard error is a terminal)."""
    try:
        from tqdm import tqdm  # type: ignore[import-untyped]
    except ImportError:  # tqdm comes with the [cv] extra; without it, no bar
        return _NoBar()
    disable = None if enabled is None else (not enabled)
    return tqdm(total=total, desc=desc, file=sys.stderr, disable=disable, unit="item", dynamic_ncols=True, leave=False)


class _NoBar:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def update(self, n: int = 1) -> None:
        pass


def ordered_map(
    func: Callable[[T], R],
    items: Iterable[T],
    *,
    workers: int | None = None,
    total: int | None = None,
    desc: str = "",
    show_progress: bool | None = None,
    window: int | None = None,
) -> Iterator[tuple[T, R | None, BaseException | None]]:
    """Yields ``(item, func(item), None)`` or ``(item, None, error)`` for every item, in input
    order, running up to ``workers`` calls at once with at most ``window`` (default 2 × workers)
    items in flight."""
    workers = workers or default_workers()
    window = window or 2 * workers
    with progress_bar(total, desc, show_progress) as bar:
        if workers <= 1:
            for item in items:
                try:
                    result, error = func(item), None
                except Exception as e:
                    result, error = None, e
                bar.update(1)
                yield item, result, error
            return
        pending: deque[tuple[T, Future]] = deque()
        with ThreadPoolExecutor(max_workers=workers) as pool:
            try:
                for item in items:
                    pending.append((item, pool.submit(func, item)))
                    while len(pending) >= window:
                        yield _oldest_result(pending, bar)
                while pending:
                    yield _oldest_result(pending, bar)
            finally:
                for _, future in pending:
                    future.cancel()


def _oldest_result(pending: deque, bar) -> tuple:
    item, future = pending.popleft()
    error = future.exception()
    bar.update(1)
    return item, (None if error else future.result()), error
