"""The native FMU: a C99 runtime (``runtime/``, package data), a generated header with
the model's numbers, compiled for Linux, Windows and macOS; no Python at run time."""

from .build import NativeOptions, build_native_fmu

__all__ = ["NativeOptions", "build_native_fmu"]
