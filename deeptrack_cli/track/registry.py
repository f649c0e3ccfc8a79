"""Policies looked up by name: one registry per loop, filled by the modules of its folder."""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable, Iterable
from typing import Any

from deeptrack_cli.errors import UserInputError


class Registry(dict):
    """name -> policy class; ``register`` is the decorator a policy module uses."""

    def __init__(self, what: str):
        super().__init__()
        self.what = what  # how an unknown name is reported, e.g. 'continuous policy'

    def register(self, name: str) -> Callable[[type], type]:
        def decorate(cls: type) -> type:
            cls.name = name
            self[name] = cls
            return cls
        return decorate

    def known(self) -> list[str]:
        return sorted(self)

    def check(self, names: Iterable[str]) -> None:
        for name in names:
            if name not in self:
                raise UserInputError(f"unknown {self.what} {name!r}; known policies: {', '.join(self.known())}")

    def make(self, name: str, context: Any):
        self.check((name,))
        return self[name](context)


def import_policies(package: str, path: Iterable[str]) -> None:
    """Import every module of a policy folder but its base, so each registers itself."""
    for module in pkgutil.iter_modules(path):
        if module.name != "base":
            importlib.import_module(f"{package}.{module.name}")
