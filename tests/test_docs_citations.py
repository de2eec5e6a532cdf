"""Every citation in the code and the documentation names a file of the repository.

The code once cited the specification documents the project started from, which live outside
the repository.  docs/theory.md and docs/interface.md replace them with the same section
numbers: "theory 6.3" is section 6.3 of docs/theory.md, "interface section 3" is section 3 of
docs/interface.md.  These tests find citations of files outside the repository and citations
of sections that do not exist.
"""

from __future__ import annotations

import re
from pathlib import Path

from conftest import ROOT

#: what is scanned: these folders (recursively) and files of the repository
SCANNED = ("filvtk", "plugins", "tests", "benchmarks", "docs", "examples", "README.md")
TEXT_SUFFIXES = (".py", ".md", ".toml", ".txt", ".rst", ".cfg", ".ini", ".sh")
THIS = Path(__file__).resolve()

#: citations of documents outside the repository: the starting specification's files (by their
#: upper-case names), the thesis fragments (cited as "seeds 2.107" or "[seed]") and the
#: shared folder they lived in
OUTSIDE = re.compile(r"\bMATH\b|\bINTERFACE\b|\bDESIGN\b|\bENVIRONMENT\.md|\bseeds?\s+\(?\d"
                     r"|\[seed\]|\.\./seeds|\.\./shared|/work/shared|shared/spec")
#: "theory 6.3", "theory 5.4a", "docs/theory.md section 6.3", "theory section 7"
THEORY = re.compile(r"\b(?:docs/)?theory(?:\.md)?,?\s+(?:sections?\s+|§\s*)?"
                    r"(\d+(?:\.\d+[a-z]?)?)(?![\d.]*\d)", re.IGNORECASE)
#: "interface section 3", "docs/interface.md section 3"
INTERFACE_SECTION = re.compile(r"\b(?:docs/)?interface(?:\.md)?,?\s+(?:sections?|§)\s*(\d+)\b",
                               re.IGNORECASE)
#: a numbered heading "## 5.4a Title" or "## 5. Title"
HEADING = re.compile(r"^#{1,6}\s+(\d+(?:\.\d+[a-z]?)*)\.?\s", re.MULTILINE)

#: the sections of the starting specifications, whose numbers existing citations use
SPEC_THEORY_SECTIONS = {
    "1", "1.1", "1.2", "2", "3", "3.1", "3.2", "3.3", "3.4", "3.5", "4", "4.1", "4.2", "4.3",
    "5", "5.1", "5.2", "5.3", "5.4", "5.4a", "5.5", "5.6", "6", "6.1", "6.2", "6.3", "6.4",
    "7", "8", "8.1", "8.2", "8.3", "8.4", "8.5", "8.6", "8.7", "9"}
SPEC_INTERFACE_SECTIONS = {"1", "2", "3", "4", "5", "6"}


def scanned_files() -> list[Path]:
    """The text files of the scanned parts of the repository (this file excluded: it names the
    patterns it looks for)."""
    files = []
    for name in SCANNED:
        path = ROOT / name
        candidates = [path] if path.is_file() else sorted(path.rglob("*"))
        files += [p for p in candidates if p.is_file() and p.suffix in TEXT_SUFFIXES
                  and "__pycache__" not in p.parts and ".venv" not in p.parts
                  and p.resolve() != THIS]
    return files


def sections(text: str) -> set[str]:
    """The section numbers of a document's numbered headings."""
    return set(HEADING.findall(text))


def outside_citations(text: str) -> list[tuple[int, str]]:
    """(line number, line) of every line that cites a document outside the repository."""
    return [(i, line.strip()) for i, line in enumerate(text.splitlines(), start=1)
            if OUTSIDE.search(line)]


def dangling(text: str, pattern: re.Pattern, existing: set[str]) -> list[tuple[int, str]]:
    """(line number, cited section) of every citation by ``pattern`` of a section that is not
    in ``existing``."""
    return [(i, m.group(1)) for i, line in enumerate(text.splitlines(), start=1)
            for m in pattern.finditer(line) if m.group(1) not in existing]


def _report(found: dict[Path, list[tuple[int, str]]]) -> str:
    return "\n".join(f"{path.relative_to(ROOT)}:{i}: {what}"
                     for path, hits in found.items() for i, what in hits)


def _theory_sections() -> set[str]:
    return sections((ROOT / "docs" / "theory.md").read_text(encoding="utf-8"))


def _interface_sections() -> set[str]:
    return sections((ROOT / "docs" / "interface.md").read_text(encoding="utf-8"))


# --- the two documents keep the numbering that existing citations use ---------------------------
def test_theory_keeps_every_section_number_of_the_specification():
    missing = SPEC_THEORY_SECTIONS - _theory_sections()
    assert not missing, f"docs/theory.md lacks sections {sorted(missing)}"


def test_interface_keeps_every_section_number_of_the_specification():
    missing = SPEC_INTERFACE_SECTIONS - _interface_sections()
    assert not missing, f"docs/interface.md lacks sections {sorted(missing)}"


# --- citations ---------------------------------------------------------------------------------
def test_no_file_cites_a_document_outside_the_repository():
    found = {p: hits for p in scanned_files()
             if (hits := outside_citations(p.read_text(encoding="utf-8", errors="replace")))}
    assert not found, ("cite docs/theory.md ('theory 6.3') or docs/interface.md ('interface "
                       "section 3') instead:\n" + _report(found))


def test_every_theory_citation_names_an_existing_section():
    existing = _theory_sections()
    found = {p: hits for p in scanned_files()
             if (hits := dangling(p.read_text(encoding="utf-8", errors="replace"), THEORY,
                                  existing))}
    assert not found, "citations of sections docs/theory.md does not have:\n" + _report(found)


def test_every_interface_citation_names_an_existing_section():
    existing = _interface_sections()
    found = {p: hits for p in scanned_files()
             if (hits := dangling(p.read_text(encoding="utf-8", errors="replace"),
                                  INTERFACE_SECTION, existing))}
    assert not found, "citations of sections docs/interface.md does not have:\n" + _report(found)


# --- the scanners themselves ----------------------------------------------------------------------
def test_scanners_find_what_they_look_for_and_nothing_else():
    text = ("Bands on the imaginary axis (MATH 6.3).\n"
            "Output folder of INTERFACE section 3.\n"
            "Self-contact (seeds 2.90 and 2.107).\n"
            "random_curve(n, seed=3) with several seeds\n"
            "see theory 6.3, docs/theory.md section 5.4a and theory 12.1\n"
            "the interface section 3 and docs/interface.md section 9\n")
    assert [i for i, _ in outside_citations(text)] == [1, 2, 3]
    existing = {"5.4a", "6.3", "3"}
    assert dangling(text, THEORY, existing) == [(5, "12.1")]
    assert dangling(text, INTERFACE_SECTION, existing) == [(6, "9")]
    assert sections("## 5. Rod\n### 5.4a Runs\ntext 7.1 here\n#### 7.6 Guards (new)\n") == \
        {"5", "5.4a", "7.6"}
    assert "filvtk/__init__.py" in {str(p.relative_to(ROOT)) for p in scanned_files()}
