"""Compiled kernels: numba's `njit`, cached on disk, so each kernel compiles once per install.

Why numba: one IK solve is a few hundred floating-point operations spread over ~100 small
steps (candidates, branch choice, unwrapping, limits); numpy spends ~1 µs on each step for a
single sample, so a solve cost 150–2500 µs. The same steps written as loops over samples and
compiled cost ~1 µs per sample, for one sample or a million, from one copy of the math.

Kernels pass their arguments and results as typed records (NamedTuples). The entry kernels,
the few that Python calls, take and give them as plain tuples of their fields instead and
rebuild them inside: numba types a plain tuple from a cached fingerprint but a named one field by
field in Python (~0.6 µs a field), and boxes a named result by unpickling its class (~1 µs),
on every call.

Compiling every kernel takes about a minute and a half, so it is done ahead: `pip install`
runs `armctl.kinematics.warmup` (so does `armctl compile`), and later processes load the
compiled code from the cache. The cache (`CACHE_DIR`) is one directory named by a hash of
every kernel module's source (`KERNEL_MODULES`; kernels inline kernels of other modules, so
an edit of any of them starts a fresh cache), of numba's version and of Python's; it sits in
the user's cache directory, so the installed package and a source tree with the same sources
share it. A kernel compiled where no cache entry fits says so through `compile_notice`.
"""

from __future__ import annotations

import hashlib
import os
import platform
import shutil
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numba
from numba.core import caching, event

# every module a kernel's source comes from, dotted under armctl/: the kinematics kernels and the
# formulas they share with numpy code
KERNEL_MODULES = ("kinematics.compiled", "kinematics.scalar_ops", "kinematics.chain", "kinematics.branch_choice",
                  "kinematics.group_ik", "kinematics.reach", "kinematics.spherical_ik", "kinematics.planar_ik",
                  "rotation.formulas")
KEPT_CACHES = 3  # kernel caches of other sources kept beside this one (older ones are removed)


def _source_digest() -> str:
    """Hash of the kernel sources, numba's version and Python's; "" where the sources cannot be read."""
    package = Path(__file__).parents[1]
    try:
        sources = b"".join((package / f"{name.replace('.', '/')}.py").read_bytes() for name in KERNEL_MODULES)
    except OSError:  # no source files (imported from a zip): compile in every process
        return ""
    versions = f"numba {numba.__version__} python {platform.python_version()}".encode()
    return hashlib.sha256(sources + versions).hexdigest()


def _cache_dir(digest: str) -> str:
    """The kernel cache: kernels-<digest> in the first writable of $NUMBA_CACHE_DIR, the user's
    cache directory, the package's __pycache__, the temporary directory; "" if none is."""
    if not digest:
        return ""
    user_cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "armctl"
    roots = [Path(numba.config.CACHE_DIR)] if numba.config.CACHE_DIR else []
    for root in (*roots, user_cache, Path(__file__).parent / "__pycache__", Path(tempfile.gettempdir()) / "armctl"):
        path = root / f"kernels-{digest[:16]}"
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError:
            continue
        if os.access(path, os.W_OK):
            _prune(path)
            return str(path)
    return ""


def _prune(keep: Path) -> None:
    """Remove the kernel caches of old sources beside `keep`, all but the KEPT_CACHES newest."""
    others = sorted((p for p in keep.parent.glob("kernels-*") if p != keep and p.is_dir()),
                    key=lambda p: p.stat().st_mtime, reverse=True)
    for old in others[KEPT_CACHES:]:
        shutil.rmtree(old, ignore_errors=True)


SOURCE_DIGEST = _source_digest()
CACHE_DIR = _cache_dir(SOURCE_DIGEST)


class _KernelLocator(caching._CacheLocator):
    """numba's cache locator for armctl's kernels: all in CACHE_DIR, fresh while the kernel
    sources are (numba's own locators key each file by its path and its content alone)."""

    def __init__(self, py_func):
        self._lineno = py_func.__code__.co_firstlineno

    def get_cache_path(self) -> str:
        return CACHE_DIR

    def get_source_stamp(self) -> str:
        return SOURCE_DIGEST

    def get_disambiguator(self) -> str:
        return str(self._lineno)

    @classmethod
    def from_function(cls, py_func, py_file):
        locator = cls(py_func)
        try:
            locator.ensure_cache_path()
        except OSError:
            return None
        return locator


_CompileResultCacheImpl = getattr(caching, "CompileResultCacheImpl", None) or caching._CompileResultCacheImpl


class _KernelCacheImpl(_CompileResultCacheImpl):
    _locator_classes = [_KernelLocator]


class _KernelCache(caching.FunctionCache):
    _impl_class = _KernelCacheImpl


def kernel(function):
    """`function` compiled with numba on first call (division by zero giving inf/NaN as numpy
    does), cached in CACHE_DIR."""
    dispatcher = numba.njit(error_model="numpy")(function)
    if CACHE_DIR:
        dispatcher._cache = _KernelCache(function)  # what njit(cache=True) sets, with armctl's locator
    return dispatcher


class _CompileWatch(event.Listener):
    """Hears numba compile a kernel (a cache miss): says so when the first compile starts and
    counts the time spent compiling (nested compiles of the kernels a kernel calls count once)."""

    def __init__(self, say: Callable[[str], None]):
        self.say = say
        self.depth = 0
        self.started = 0.0
        self.seconds = 0.0

    def on_start(self, ev) -> None:
        if self.depth == 0:
            if self.seconds == 0.0:
                self.say("compiling the kinematics kernels (once per install; `armctl compile` does it ahead)")
            self.started = time.perf_counter()
        self.depth += 1

    def on_end(self, ev) -> None:
        self.depth -= 1
        if self.depth == 0:
            self.seconds += time.perf_counter() - self.started


@contextmanager
def compile_notice(say: Callable[[str], None]) -> Iterator[None]:
    """While the block runs, `say` (a line, for people) when a kernel has to be compiled, and
    at the end how long compiling took; nothing when every kernel came from the cache."""
    watch = _CompileWatch(say)
    event.register("numba:compile", watch)
    try:
        yield
    finally:
        event.unregister("numba:compile", watch)
        if watch.seconds:
            say(f"compiled the kinematics kernels in {watch.seconds:.1f} s")
