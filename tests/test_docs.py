"""The docs match the code: the README is a front page with the two commands at its top, every
setting is in docs/deployment.md's table, every relative link resolves, and each benchmark
table says its command, date and machine."""

from __future__ import annotations

import re

from service.settings import Settings
from tests.live_server import ROOT

DOCS = sorted((ROOT / "docs").glob("*.md"))


def test_the_readme_is_a_front_page_with_the_two_commands_on_top():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 150, len(lines)
    top = "\n".join(lines[:30])
    assert "nbar demo" in top and "nbar serve" in top and "python -m pytest" in top
    assert "curl" in "\n".join(lines) and "import planner" in "\n".join(lines)


def test_every_setting_is_in_the_deployment_table():
    text = (ROOT / "docs" / "deployment.md").read_text()
    rows = set(re.findall(r"^\| `(NBAR_[A-Z_]+)` \|", text, flags=re.M))
    assert rows == {f"NBAR_{name.upper()}" for name in Settings.model_fields}


def test_every_relative_link_resolves():
    assert len(DOCS) >= 8
    for page in [ROOT / "README.md", *DOCS]:
        for target in re.findall(r"\]\(([^)#:]+)(?:#[^)]*)?\)", page.read_text()):
            assert (page.parent / target).exists(), f"{page.name} links to {target}, which is not there"


def test_each_benchmark_table_says_its_command_date_and_machine():
    text = (ROOT / "docs" / "benchmarks.md").read_text()
    sections = [s for s in re.split(r"(?m)^## ", text)[1:] if "\n|" in s]
    assert len(sections) >= 5
    for section in sections:
        head = section.split("\n", 1)[0]
        assert "python -m bench." in section, head
        assert re.search(r"20\d\d-\d\d-\d\d", section), f"{head}: no date"
        assert "core" in section, f"{head}: no machine"
