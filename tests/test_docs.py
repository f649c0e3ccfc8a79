"""The docs stay true to the code: the command reference is generated, links resolve, the README stays short."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from deeptrack_cli.cli.manual import REGENERATE, render_manual

ROOT = Path(__file__).resolve().parent.parent
README_MAX_LINES = 250
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")


def relative_links(page: Path) -> list[str]:
    """Every link target of a Markdown page that is a path in this repository (no URL, no bare anchor)."""
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.DOTALL)  # code blocks hold no links
    targets = [match.group(1) for match in LINK.finditer(text)]
    return [t for t in targets if not re.match(r"[a-z][a-z0-9+.-]*:", t) and not t.startswith("#")]


def test_the_command_reference_is_the_generated_one():
    assert (ROOT / "docs" / "cli.md").read_text() == render_manual(), \
        f"docs/cli.md differs from the commands; regenerate it: {REGENERATE}"


def test_the_reference_names_every_command_and_option():
    import typer

    from deeptrack_cli.cli.main import app

    manual = render_manual()
    for name, command in typer.main.get_command(app).commands.items():
        assert f"## `deeptrack {name}`" in manual, name
        for param in command.params:
            if param.param_type_name == "option":
                assert f"`{param.opts[0]}`" in manual.split(f"## `deeptrack {name}`")[1], (name, param.opts)


def test_the_readme_is_a_front_page():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= README_MAX_LINES, f"README.md has {len(lines)} lines, at most {README_MAX_LINES}"


@pytest.mark.parametrize("page", [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))],
                         ids=lambda page: str(page.relative_to(ROOT)))
def test_every_relative_link_points_at_a_file(page):
    missing = [target for target in relative_links(page)
               if not (page.parent / target.split("#")[0]).exists()]
    assert not missing, f"{page.relative_to(ROOT)} links to missing files: {', '.join(missing)}"


def test_the_link_finder_sees_links_and_skips_urls(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("[a](docs/a.md) ![b](b.png) [c](https://x.org) [d](#anchor) [e](e.md#part)\n"
                    "```\n[not](code.md)\n```\n")
    assert relative_links(page) == ["docs/a.md", "b.png", "e.md#part"]
