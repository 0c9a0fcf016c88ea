"""One line on stderr the first time a family of compiled kernels has to be compiled.

numba compiles a kernel on its first call and, with ``cache=True``, stores the machine
code next to the source (``__pycache__/*.nbi, *.nbc``); later runs load it in
milliseconds.  A cold first run can spend tens of seconds compiling without a word, so
the project's entry points call :func:`notice` before the first call of a family, e.g.
"schonflies_env: compiling the controller kernels once (~10 s); later runs load them from
the cache".  It prints only when some kernel of the family is neither in memory nor in
numba's cache index (a best effort: numba's cache internals are read defensively, an
unreadable cache counts as cached and prints nothing).

numba keys a kernel's cache on the kernel's own source file only, while a cached kernel
also holds the code it inlines or calls from other files (the control laws, the robot
kernels, the episode step).  :func:`refresh` therefore drops a kernel's cache when one of
the files it depends on has changed since the cache was written (a stamp next to it), so
an edited law never runs from a stale cache.
"""

from __future__ import annotations

import hashlib
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

_SEEN: set[str] = set()


def is_cached(dispatcher: Any) -> bool:
    """Whether the numba dispatcher has a compiled or cached overload (any signature)."""
    if getattr(dispatcher, "overloads", None):
        return True
    try:
        return bool(dispatcher._cache._cache_file._load_index())
    except Exception:  # noqa: BLE001 - private numba API: never fail because of a notice
        return True


def notice(family: str, dispatchers: Sequence[Any], seconds: float) -> bool:
    """Print the one-line notice for ``family`` if some of its kernels must compile.

    Called once per family and process (later calls return at once).

    :param seconds: the compile time measured for the family on a cold cache.
    :returns: whether the notice was printed.
    """
    if family in _SEEN:
        return False
    _SEEN.add(family)
    if all(is_cached(d) for d in dispatchers):
        return False
    print(f"schonflies_env: compiling the {family} kernels once (~{seconds:.0f} s); later runs "
          "load them from the cache", file=sys.stderr, flush=True)
    return True


def refresh(dispatcher: Any, sources: Sequence[str | Path]) -> bool:
    """Delete ``dispatcher``'s cache files if ``sources`` changed since they were written.

    Call before the kernel's first call in the process.  The stamp (a hash of the
    sources' bytes) is kept in ``<index>.deps``; a cache without a stamp counts as stale.
    :returns: whether a cache was dropped.
    """
    try:
        index = Path(dispatcher._cache._cache_file._index_path)
        stamp = hashlib.sha256(b"".join(Path(f).read_bytes() for f in sources)).hexdigest()
    except Exception:  # noqa: BLE001 - private numba API: never fail because of a cache
        return False
    mark = index.with_name(index.name + ".deps")
    if mark.exists() and mark.read_text() == stamp:
        return False
    prefix = index.name[: -len(".nbi")]
    dropped = False
    for f in [index, *index.parent.glob(prefix + ".*.nbc")]:
        if f.exists():
            f.unlink(missing_ok=True)
            dropped = True
    try:
        mark.write_text(stamp)
    except OSError:
        pass
    return dropped


__all__ = ["is_cached", "notice", "refresh"]
