"""The documentation's references resolve: every ``docs/bench/*`` and ``docs/figures/*`` file that a
page or script names exists, relative links and in-page anchors point somewhere, and markdown
tables keep one column count per table (a bare ``|`` inside a cell would split it)."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PAGES = sorted([ROOT / "README.md", ROOT / "CHANGELOG.md", *(ROOT / "docs").glob("*.md")])
SOURCES = PAGES + sorted(
    [*(ROOT / "docs" / "scripts").glob("*.py"), *(p for p in (ROOT / "tools" / "device").glob("*") if p.is_file())]
)
DATA_REF = re.compile(r"docs/(?:bench|figures)/[A-Za-z0-9_.\-]+\.(?:json|png)")
LINK = re.compile(r"\]\(([^)\s]+)\)")


def _anchor(heading: str) -> str:
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def test_named_bench_and_figure_files_exist():
    missing = []
    for f in SOURCES:
        for ref in DATA_REF.findall(f.read_text(errors="replace")):
            # an --out target of a usage example need not exist; every other reference must
            if not (ROOT / ref).exists() and "--out " + ref not in f.read_text(errors="replace"):
                missing.append(f"{f.relative_to(ROOT)}: {ref}")
    assert not missing, missing


def test_links_and_anchors_resolve():
    broken = []
    for page in PAGES:
        text = page.read_text()
        anchors = {_anchor(h) for h in re.findall(r"^#+ (.*)$", text, re.M)}
        for target in LINK.findall(text):
            if target.startswith(("http://", "https://", "mailto:")):
                continue
            path, _, anchor = target.partition("#")
            if path and not (page.parent / path).exists():
                broken.append(f"{page.relative_to(ROOT)}: {target}")
            elif not path and anchor not in anchors:
                broken.append(f"{page.relative_to(ROOT)}: #{anchor}")
    assert not broken, broken


def test_tables_keep_their_column_count():
    bad = []
    for page in PAGES:
        width, fenced = None, False
        for i, line in enumerate(page.read_text().splitlines(), 1):
            if line.startswith("```"):
                fenced = not fenced
            if fenced or not line.startswith("|"):
                width = None
                continue
            pipes = line.count("|") - line.count("\\|")
            if width is None:
                width = pipes
            elif pipes != width:
                bad.append(f"{page.relative_to(ROOT)}:{i}: {pipes} pipes, the header has {width}")
    assert not bad, bad
