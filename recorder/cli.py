"""Subcommands owned by the recorder package: ``xbus``, ``emulate``, ``survey``, ``walk``, ``recover``."""

from __future__ import annotations

import argparse
import importlib

_MODULES = ("xbus_cli", "record_cli")


def register(sub: argparse._SubParsersAction) -> None:
    for name in _MODULES:
        importlib.import_module(f"{__package__}.{name}").register(sub)
