"""Policies looked up by name, in one registry filled by the modules of this folder."""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable, Iterable
from typing import Any

from deeptrack_cli.errors import UserInputError


class Registry(dict):
    """name -> {mode: policy class}; ``register`` is the decorator a policy module uses.

    A policy that works the same in both modes is one class; one whose way of working differs
    by mode (what it reads from a pair and from a stream of frames) is one class per mode under
    the same name, each naming its ``modes``. The mode is asked here, once, when a policy is made.
    """

    def register(self, name: str) -> Callable[[type], type]:
        def decorate(cls: type) -> type:
            cls.name = name
            family = self.setdefault(name, {})
            for mode in cls.modes:
                if mode in family:
                    raise ValueError(f"policy {name!r} is registered twice for {mode} mode")
                family[mode] = cls
            return cls
        return decorate

    def known(self, mode: str | None = None) -> list[str]:
        """The names, of every policy or of those that run in ``mode``."""
        return sorted(name for name, family in self.items() if mode is None or mode in family)

    def check(self, names: Iterable[str], mode: str) -> None:
        """Every name is a policy that runs in ``mode``."""
        for name in names:
            if name not in self:
                raise UserInputError(f"unknown policy {name!r}; known {mode} policies: {', '.join(self.known(mode))}")
            if mode not in self[name]:
                raise UserInputError(f"policy {name!r} does not run in {mode} mode; "
                                     f"use one of {', '.join(self.known(mode))}")

    def policy_class(self, name: str, mode: str) -> type:
        """The class of policy ``name`` in ``mode`` (checked)."""
        self.check((name,), mode)
        return self[name][mode]

    def check_setup(self, name: str, context: Any) -> None:
        """Refuse, before any work, a run that cannot make policy ``name`` (a missing or unfit checkpoint)."""
        self.policy_class(name, context.mode).check_setup(context)

    def make(self, name: str, context: Any):
        return self.policy_class(name, context.mode)(context)


def import_policies(package: str, path: Iterable[str]) -> None:
    """Import every policy module of a folder, so each registers itself."""
    for module in pkgutil.iter_modules(path):
        if module.name not in ("base", "registry", "history", "drivers"):
            importlib.import_module(f"{package}.{module.name}")
