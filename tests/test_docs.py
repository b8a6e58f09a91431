"""The documentation's relative links point at files that exist."""
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


def _pages():
    yield ROOT / "README.md"
    yield from (ROOT / "docs").rglob("*.md")
    yield from (ROOT / "src" / "visuotactile" / "models" / "weights").glob("*.md")


def test_relative_links_resolve():
    broken = []
    for page in _pages():
        for target in LINK.findall(page.read_text()):
            if "://" in target or target.startswith("mailto:"):
                continue
            if not (page.parent / target).exists():
                broken.append(f"{page.relative_to(ROOT)} -> {target}")
    assert broken == []


def test_no_citation_leaves_the_repository():
    # docstrings cite the papers or docs/architecture.md, never a file outside the repository
    outside = [str(p.relative_to(ROOT)) for p in (ROOT / "src").rglob("*.py")
               if re.search(r"REFERENCE\.md|DESIGN\.md", p.read_text())]
    assert outside == []
