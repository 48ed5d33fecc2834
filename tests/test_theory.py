"""Every citation of the theory document resolves to a heading of docs/theory.md.

Code, messages, tests, scenarios and reports cite ``docs/theory.md`` as "theory §4"
(a section) and "theory E13" or "erratum E2" (an erratum of §11). A section is a
heading ``## §N.``, an erratum a heading ``### EN.``. The paper's own sections are
roman (``paper §III``) and are not citations of the document.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
THEORY = ROOT / "docs" / "theory.md"

#: A section token (§4) anywhere, an erratum token (E13; one or two digits, so that
#: lint codes such as E731 are not taken for errata).
_SECTION = re.compile(r"§(\d+)")
_ERRATUM = re.compile(r"\bE(\d{1,2})\b")


def _headings(text: str) -> tuple[set[int], set[int]]:
    sections = {int(m) for m in re.findall(r"^## §(\d+)\.", text, re.M)}
    errata = {int(m) for m in re.findall(r"^### E(\d+)\.", text, re.M)}
    return sections, errata


def unresolved(text: str, sections: set[int], errata: set[int]) -> list[str]:
    """The citations in ``text`` that name no heading, as ``"§13"`` or ``"E16"``."""
    bad = [f"§{n}" for n in map(int, _SECTION.findall(text)) if n not in sections]
    for line in text.splitlines():
        if "noqa" in line:  # lint codes
            continue
        bad += [f"E{n}" for n in map(int, _ERRATUM.findall(line)) if n not in errata]
    return bad


def _cited_files() -> list[Path]:
    parts = [
        *(ROOT / "tt1d_ctrl").rglob("*.py"),
        *(ROOT / "derivations").glob("*.py"),
        *(ROOT / "tests").glob("*.py"),
        *(ROOT / "sims").glob("*.toml"),
        *(ROOT / "reports").rglob("*.md"),
        ROOT / "README.md",
        THEORY,
    ]
    # This file cites wrong numbers on purpose, to show that they are caught.
    return sorted(p for p in parts if p != Path(__file__).resolve())


def test_theory_document_numbers_every_section_and_erratum():
    sections, errata = _headings(THEORY.read_text())
    assert sections == set(range(1, 14)), sorted(sections)
    assert errata == set(range(1, 16)), sorted(errata)


@pytest.mark.parametrize("path", _cited_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_every_citation_resolves(path):
    sections, errata = _headings(THEORY.read_text())
    text = path.read_text()
    assert not unresolved(text, sections, errata)
    # The team-internal specification the document grew out of is not cited.
    assert not re.search(r"\bSPEC\b", text), "cite docs/theory.md as 'theory §N'"


def test_an_unknown_citation_is_reported():
    sections, errata = _headings(THEORY.read_text())
    text = "see theory §4 and theory §14;\nerratum E2, E16\nx = 1  # noqa: E731"
    assert unresolved(text, sections, errata) == ["§14", "E16"]
