"""Every design citation in code, tests, params, the README and docs/results.md points at a section
of docs/design.md that exists; none points at a file outside the repository."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CITED = [*ROOT.glob("ise/**/*.py"), *ROOT.glob("stages/*.py"), *ROOT.glob("tests/**/*.py"),
         *ROOT.glob("benchmarks/*.py"), ROOT / "README.md", ROOT / "params.yaml", ROOT / "dvc.yaml",
         ROOT / "Makefile", ROOT / "docs" / "results.md"]
CITATION = re.compile(r"design(?:\.md)? (§[A-Z]?\d+(?:\.\d+)?|§S rule \d+)")
OUTSIDE = re.compile(r"\b(SPEC|REFERENCE|STYLE)(\.md)? ?(§|[AB]§|rule\b)|\b(SPEC|REFERENCE|STYLE)\.md\b|\.\./shared|[^§\w][AB]§\d")


def _sections() -> set[str]:
    text = (ROOT / "docs" / "design.md").read_text()
    heads = set(re.findall(r"^#+ (§[A-Z]?\d+(?:\.\d+)?)\b", text, re.M))
    style = text[text.index("## §S Code style"):]
    rules = {f"§S rule {n}" for n in re.findall(r"^(\d+)\. \*\*", style, re.M)}
    return heads | rules | {"§S"}


def test_every_design_citation_names_an_existing_section():
    sections = _sections()
    assert {"§1", "§7", "§A4", "§A12", "§B2.6", "§B5.6", "§S rule 7"} <= sections
    bad, n = [], 0
    for f in CITED:
        if f == Path(__file__):
            continue
        for i, line in enumerate(f.read_text().splitlines(), 1):
            for sec in CITATION.findall(line):
                n += 1
                if sec not in sections:
                    bad.append(f"{f.relative_to(ROOT)}:{i}: design {sec}")
    assert n > 100, "the citation pattern no longer finds the code's citations"
    assert not bad, "citations of sections docs/design.md does not have:\n" + "\n".join(bad)


def test_no_citation_points_outside_the_repository():
    bad = [f"{f.relative_to(ROOT)}:{i}: {line.strip()}" for f in CITED if f != Path(__file__)
           for i, line in enumerate(f.read_text().splitlines(), 1) if OUTSIDE.search(line)]
    assert not bad, "citations of files outside the repository:\n" + "\n".join(bad)
