"""Continuous policies looked up by name; every module in this folder registers its own."""

from __future__ import annotations

import importlib
import pkgutil

from deeptrack_cli.errors import UserInputError
from deeptrack_cli.track.continuous.policies.base import REGISTRY, ServoContext, ServoPolicy

for _module in pkgutil.iter_modules(__path__):
    if _module.name != "base":
        importlib.import_module(f"{__name__}.{_module.name}")


def known_policies() -> list[str]:
    return sorted(REGISTRY)


def check_policy_names(names: tuple[str, ...]) -> None:
    for name in names:
        if name not in REGISTRY:
            raise UserInputError(f"unknown continuous policy {name!r}; known policies: {', '.join(known_policies())}")


def make_policy(name: str, context: ServoContext) -> ServoPolicy:
    check_policy_names((name,))
    return REGISTRY[name](context)
