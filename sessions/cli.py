"""Subcommands owned by the sessions package: ``simulate``, ``import`` and ``session``."""

from __future__ import annotations

import argparse
import importlib

_MODULES = ("simulate_cli", "import_cli", "session_cli")


def register(sub: argparse._SubParsersAction) -> None:
    for name in _MODULES:
        importlib.import_module(f"{__package__}.{name}").register(sub)
