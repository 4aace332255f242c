"""casadi.Function -> C source -> compiled shared library (cached) -> loaded back; embedded bundle.

Imports ``symbolic`` only.
"""

#: Marks this project's package (``fnnsmc_cg`` refuses another project's package of the same name).
__fnnsmc_cg__ = True

from codegen.bundle import PRECISIONS, Bundle, bundle_sources, kernel_function, write_bundle
from codegen.compile import (NON_LIBRARY_FLAGS, CacheWarning, verify_library, DEFAULT_FLAGS, STRICT_FLAGS, cache_key,
                             compile_function, compile_library, compiler_available, compiler_version, default_cache_dir,
                             find_compiler, generate_files, generate_source, resolve_flags)
from codegen.cross import CrossReport, arm_toolchain_available, cross_build, install_arm_toolchain
from codegen.precision import to_single_precision

__all__ = [
    "DEFAULT_FLAGS", "STRICT_FLAGS", "cache_key", "compile_function", "compile_library", "compiler_available",
    "compiler_version", "default_cache_dir", "find_compiler", "generate_files", "generate_source", "resolve_flags",
    "to_single_precision", "NON_LIBRARY_FLAGS", "CacheWarning", "verify_library",
    "PRECISIONS", "Bundle", "bundle_sources", "kernel_function", "write_bundle",
    "CrossReport", "arm_toolchain_available", "cross_build", "install_arm_toolchain",
]
