"""Policies looked up by name, in one registry filled by the modules of this folder."""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable, Iterable
from typing import Any

from deeptrack_cli.errors import UserInputError


class Registry(dict):
    """name -> policy class; ``register`` is the decorator a policy module uses."""

    def register(self, name: str) -> Callable[[type], type]:
        def decorate(cls: type) -> type:
            cls.name = name
            self[name] = cls
            return cls
        return decorate

    def known(self, mode: str | None = None) -> list[str]:
        """The names, of every policy or of those that run in ``mode``."""
        return sorted(name for name, cls in self.items() if mode is None or mode in cls.modes)

    def check(self, names: Iterable[str], mode: str) -> None:
        """Every name is a policy that runs in ``mode``."""
        for name in names:
            if name not in self:
                raise UserInputError(f"unknown policy {name!r}; known {mode} policies: {', '.join(self.known(mode))}")
            if mode not in self[name].modes:
                raise UserInputError(f"policy {name!r} does not run in {mode} mode; "
                                     f"use one of {', '.join(self.known(mode))}")

    def make(self, name: str, context: Any):
        self.check((name,), context.mode)
        return self[name](context)


def import_policies(package: str, path: Iterable[str]) -> None:
    """Import every policy module of a folder, so each registers itself."""
    for module in pkgutil.iter_modules(path):
        if module.name not in ("base", "registry", "history", "drivers"):
            importlib.import_module(f"{package}.{module.name}")
