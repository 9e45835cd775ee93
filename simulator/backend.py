"""Choose and load the Mitsuba variant, in one place.

Order of preference:

1. ``cuda_ad_spectral_polarized`` when a CUDA device is usable;
2. ``llvm_ad_spectral_polarized`` with the newest libLLVM >= 16 on the machine;
3. else one line saying what to install: the scalar variant is not offered.

``scalar_spectral_polarized`` is refused (:data:`SCALAR_REFUSAL`): polarwater's meshes are
filled through vectorized parameters and its Python plugins (the polarized sky, the lobe
BSDF, the phase functions) index Dr.Jit arrays, neither of which works on scalars, and a
scalar render of a shipped scene would take hours.

``--variant`` on the command line or the ``POLARWATER_VARIANT`` environment
variable override the choice.

drjit 1.5 aborts the whole process (``LLVM ERROR: Cannot select ... fminimum``)
when it loads libLLVM 14 or 15, so ``DRJIT_LIBLLVM_PATH`` is pointed at a newer
library *before* drjit is imported. That is why this module imports drjit and
mitsuba lazily.
"""

from __future__ import annotations

import glob
import os
import re
import sys
from functools import cache
from types import ModuleType

from polarwater_detector.errors import ConfigError

SUPPORTED_VARIANTS = (
    "cuda_ad_spectral_polarized",
    "llvm_ad_spectral_polarized",
)
SCALAR_REFUSAL = (
    "polarwater renders with a vectorized variant only (scalar_spectral_polarized is not supported: "
    "its meshes and Python plugins need Dr.Jit arrays); install libLLVM >= 16 "
    "(apt-get install libllvm19) for llvm_ad_spectral_polarized, or use a CUDA device"
)
MIN_LLVM = 16
_LLVM_GLOBS = (
    "/usr/lib/*/libLLVM-*.so*",
    "/usr/lib/*/libLLVM.so.*",
    "/usr/lib/llvm-*/lib/libLLVM*.so*",
    "/usr/local/lib/libLLVM*.so*",
)


def _llvm_version(path: str) -> int | None:
    match = re.search(r"libLLVM[-.](?:so\.)?(\d+)", os.path.basename(path))
    if match is None:
        match = re.search(r"llvm-(\d+)", path)
    return int(match.group(1)) if match else None


def find_libllvm(min_version: int = MIN_LLVM) -> str | None:
    """Return the path of the newest libLLVM >= ``min_version``, or None.

    >>> path = find_libllvm()
    >>> path is None or "LLVM" in path
    True
    """
    found: list[tuple[int, str]] = []
    for pattern in _LLVM_GLOBS:
        for path in glob.glob(pattern):
            version = _llvm_version(path)
            if version is not None and version >= min_version and os.path.isfile(path):
                found.append((version, path))
    return max(found)[1] if found else None


def configure_llvm() -> str | None:
    """Point ``DRJIT_LIBLLVM_PATH`` at a usable libLLVM unless the user set it."""
    if "drjit" in sys.modules:
        return os.environ.get("DRJIT_LIBLLVM_PATH")
    current = os.environ.get("DRJIT_LIBLLVM_PATH")
    if current and os.path.isfile(current):
        return current
    path = find_libllvm()
    if path is not None:
        os.environ["DRJIT_LIBLLVM_PATH"] = path
    return path


def validate_variant(variant: str) -> str:
    """Raise :class:`~polarwater_detector.errors.ConfigError` unless polarwater renders ``variant``."""
    if variant.startswith("scalar_"):
        raise ConfigError(f"variant {variant!r}: {SCALAR_REFUSAL}")
    if variant not in SUPPORTED_VARIANTS:
        raise ConfigError(f"unknown variant {variant!r}; choose one of {', '.join(SUPPORTED_VARIANTS)}")
    return variant


def accelerated_variant() -> str | None:
    """The vectorized variant this machine can run: CUDA, else LLVM (libLLVM >= 16), else None."""
    llvm = configure_llvm()
    import drjit as dr

    if dr.has_backend(dr.JitBackend.CUDA):
        return "cuda_ad_spectral_polarized"
    if llvm is not None and dr.has_backend(dr.JitBackend.LLVM):
        return "llvm_ad_spectral_polarized"
    return None


def choose_variant(override: str | None = None) -> str:
    """Pick the Mitsuba variant: the override, else CUDA, else LLVM, else a one-line ConfigError."""
    requested = override or os.environ.get("POLARWATER_VARIANT")
    if requested:
        return validate_variant(requested)
    accelerated = accelerated_variant()
    if accelerated is not None:
        return accelerated
    raise ConfigError(f"no CUDA device and no libLLVM >= 16: {SCALAR_REFUSAL}")


@cache
def load_mitsuba(variant: str | None = None) -> ModuleType:
    """Import mitsuba with the chosen variant set and polarwater's plugins registered."""
    chosen = choose_variant(variant)
    configure_llvm()
    import mitsuba as mi

    mi.set_variant(chosen)
    from polarwater_simulator import emitters, lobe_bsdf, phase, stochastic_texture

    emitters.register()
    lobe_bsdf.register()
    phase.register()
    stochastic_texture.register()
    return mi


def active_variant() -> str:
    """The variant mitsuba is set to, after :func:`load_mitsuba`.

    Raises
    ------
    RuntimeError
        If no variant is set yet (an internal ordering bug, not a user error).
    """
    import mitsuba as mi

    variant = mi.variant()
    if variant is None:
        raise RuntimeError("active_variant() called before load_mitsuba()")
    return variant
