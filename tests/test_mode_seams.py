"""Where the package asks which mode it runs in, or which kind of dataset a file is: a few seams, each one table or
one lookup, and nowhere else.

What differs between stop-and-go and continuous (and their datasets) is chosen at these places only;
everything else asks the object a seam gave it. A new branch on the mode elsewhere fails here: put
what differs into the seam's table instead. The count is the issue's figure of 'mode and kind
tests' (about 31 when it was filed); docs/architecture.md names the seams.
"""

from __future__ import annotations

import re
from pathlib import Path

PACKAGE = Path(__file__).parents[1] / "deeptrack_cli"
# a comparison with a mode's name, a table indexed by the mode, or a file asked its mode
ASKS = [re.compile(p) for p in (
    r"\bmode\s*(==|!=)", r"(==|!=)\s*(CONTINUOUS|STOP_AND_GO)\b", r"(==|!=)\s*\"continuous\"",
    r"(==|!=)\s*\"stop-and-go\"", r"\bmode\]", r"\bmode\)\]", r"\bkind\.name\s*(==|!=)", r"\bfile_kind_name\(")]
SEAMS = {
    "formats.py",  # MODE_FACTS: what the configs read of a mode; file_kind_name, require_mode: a file's mode
    "data/collect.py",  # RECORDINGS: what a collection of each mode records, its reader and its default scene
    "policies/registry.py",  # a policy's class for the mode it runs in
    "track/modes/__init__.py",  # the track session's mode object
    "train/kinds/__init__.py",  # dataset_kind: a file's kind object
}


def asking_lines() -> dict[str, list[str]]:
    """Module (relative path) -> its lines that ask the mode (comments left out)."""
    found: dict[str, list[str]] = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        for line in path.read_text().splitlines():
            code = line.split("#")[0]
            if code.lstrip().startswith("def ") or not any(p.search(code) for p in ASKS):
                continue
            found.setdefault(str(path.relative_to(PACKAGE)), []).append(line.strip())
    return found


def test_the_mode_is_asked_at_its_seams_only():
    outside = {module: lines for module, lines in asking_lines().items() if module not in SEAMS}
    assert not outside, f"the mode asked outside its seams (add to a seam's table instead): {outside}"


def test_the_mode_is_asked_in_at_most_five_places_each_of_which_asks():
    """The issue's goal: mode and kind tests in at most 5 places; a seam that no longer asks leaves the list."""
    assert len(SEAMS) <= 5
    assert set(asking_lines()) == SEAMS


def test_each_seam_asks_in_few_lines():
    asked = asking_lines()
    assert sum(len(lines) for lines in asked.values()) <= 2 * len(SEAMS), asked


def test_the_empty_world_is_a_world_like_the_others():
    """No module tests for a missing world, room or layout, or guesses the world from info's keys."""
    guesses = re.compile(r"\b(drawn|layout|world)\s+is\s+(not\s+)?None|\"room\"\s+(not\s+)?in\s+info|\bis_empty\b")
    found = [f"{path.relative_to(PACKAGE)}: {line.strip()}" for path in sorted(PACKAGE.rglob("*.py"))
             for line in path.read_text().splitlines() if guesses.search(line.split("#")[0])]
    assert not found, found


def test_a_policy_context_is_made_in_one_place():
    sites = [f"{path.relative_to(PACKAGE)}: {line.strip()}" for path in sorted(PACKAGE.rglob("*.py"))
             for line in path.read_text().splitlines() if re.search(r"\bPolicyContext\(", line.split("#")[0])
             and not line.lstrip().startswith("class ")]
    assert len(sites) == 1, sites
