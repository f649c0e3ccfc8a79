"""Every policy, both modes, in one registry; each module of this folder registers its own."""

from __future__ import annotations

from deeptrack_cli.policies.base import REGISTRY
from deeptrack_cli.policies.registry import import_policies

import_policies(__name__, __path__)

known_policies = REGISTRY.known
check_policy_names = REGISTRY.check
make_policy = REGISTRY.make
