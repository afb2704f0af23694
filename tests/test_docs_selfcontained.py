"""The documentation stands alone: no reference to files outside the repository, a docs page
per method linked from docs/index.md, every relative link resolves, and the seed paper is
cited correctly in the reproduction report."""

from __future__ import annotations

import re
import unicodedata
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# Names of notes that are not part of the repository.  The pattern is assembled here so that
# this file does not match itself.
_OUTSIDE = ("algorithms", "vehicle", "api", "ecosystem", "peers", "layout")
OUTSIDE_REF = re.compile(r"(?<![\w-])(?:" + "|".join(_OUTSIDE) + r")" + re.escape(".") + "md\\b")

SCANNED = ("src", "tests", "bench", "scripts", "docs", "README.md", "Makefile", "pyproject.toml")
TEXT_SUFFIXES = {".py", ".md", ".toml", ".json", ".txt", ".cfg", ".ini", ".yaml", ".yml",
                 ".html", ".csv", ""}
SKIP_DIRS = {"__pycache__", ".pytest_cache", ".ruff_cache"}

THEORY_PAGES = (
    "hammerstein.md", "moesp.md", "eiv.md", "pbsid.md", "state-regression.md", "recursive.md",
    "auv-model.md", "selection.md", "vehicle-models.md", "control.md", "experiments.md",
    "narx.md", "polynomial.md",
)

SEED_AUTHORS = "Zheping Yan, Di Wu, Jiajia Zhou and Lichao Hao"
SEED_TITLE = "Recursive subspace identification of AUV dynamic model under general noise assumption"


def _text_files():
    for name in SCANNED:
        path = ROOT / name
        if path.is_file():
            yield path
        elif path.is_dir():
            for p in sorted(path.rglob("*")):
                parts = set(p.relative_to(ROOT).parts)
                if (p.is_file() and p.suffix in TEXT_SUFFIXES and not parts & SKIP_DIRS
                        and not any(x.endswith(".egg-info") for x in parts)):
                    yield p


def test_pattern_matches_what_it_must_and_nothing_else():
    bad = ["see " + n + ".md §1.2" for n in _OUTSIDE] + ["(``" + _OUTSIDE[0] + ".md`` §9)"]
    good = ["docs/theory/vehicle-models.md", "docs/theory/recursive.md", "docs/index.md",
            "README.md", "my" + _OUTSIDE[2] + ".md"]
    assert all(OUTSIDE_REF.search(s) for s in bad)
    assert not any(OUTSIDE_REF.search(s) for s in good)


def test_no_reference_to_notes_outside_the_repository():
    hits = []
    for path in _text_files():
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        for i, line in enumerate(text.splitlines(), 1):
            if OUTSIDE_REF.search(line):
                hits.append(f"{path.relative_to(ROOT)}:{i}: {line.strip()[:100]}")
    assert not hits, f"{len(hits)} references to notes outside the repository:\n" + "\n".join(
        hits[:50])


def test_every_theory_page_exists_and_is_linked_from_the_index():
    index = (ROOT / "docs" / "index.md").read_text(encoding="utf-8")
    for page in THEORY_PAGES:
        path = ROOT / "docs" / "theory" / page
        assert path.is_file(), f"missing docs/theory/{page}"
        assert f"(theory/{page})" in index, f"docs/index.md does not link theory/{page}"
        text = path.read_text(encoding="utf-8")
        assert text.startswith("# "), f"docs/theory/{page} has no title"
        assert "## References" in text, f"docs/theory/{page} cites no literature"
        assert "auvsid." in text, f"docs/theory/{page} names no implementing module"


def test_readme_links_the_docs_index():
    assert "(docs/index.md)" in (ROOT / "README.md").read_text(encoding="utf-8")


def _slug(heading: str) -> str:
    """GitHub's heading anchor: lower case, punctuation dropped, spaces to hyphens."""
    s = heading.strip().lower()
    s = "".join(c for c in s if c in " -_" or unicodedata.category(c)[0] in "LN")
    return s.replace(" ", "-")


def _anchors(path: Path) -> set[str]:
    text = re.sub(r"```.*?```", "", path.read_text(encoding="utf-8"), flags=re.S)
    return {_slug(m.group(1)) for m in re.finditer(r"^#{1,6}\s+(.+?)\s*#*$", text, flags=re.M)}


def _links(path: Path):
    text = re.sub(r"```.*?```", "", path.read_text(encoding="utf-8"), flags=re.S)
    text = re.sub(r"`[^`\n]*`", "", text)
    for m in re.finditer(r"!?\[[^\]\n]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)", text):
        yield m.group(1)


def _markdown_files():
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def test_slug_follows_github():
    assert _slug("Separating $f$ and $g$: rank-1 factorisation") == \
        "separating-f-and-g-rank-1-factorisation"
    assert _slug("Weak pitch/depth hold for excitation") == "weak-pitchdepth-hold-for-excitation"
    assert _slug("`identify()` chooses") == "identify-chooses"


@pytest.mark.parametrize("md", _markdown_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(md):
    broken = []
    for target in _links(md):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # http:, https:, mailto:
            continue
        file_part, _, fragment = target.partition("#")
        dest = (md.parent / file_part).resolve() if file_part else md
        if not dest.exists():
            broken.append(f"{target}: no such file")
        elif not dest.is_relative_to(ROOT):
            broken.append(f"{target}: outside the repository")
        elif fragment and dest.suffix == ".md" and fragment not in _anchors(dest):
            broken.append(f"{target}: no heading with anchor #{fragment}")
    assert not broken, f"{md.relative_to(ROOT)}: " + "; ".join(broken)


def test_docs_cite_the_seed_paper_correctly():
    readme = " ".join((ROOT / "README.md").read_text(encoding="utf-8").split())
    assert SEED_AUTHORS in readme and "Article ID 547539" in readme
    for page in ("index.md", "theory/hammerstein.md", "theory/recursive.md",
                 "theory/experiments.md"):
        text = " ".join((ROOT / "docs" / page).read_text(encoding="utf-8").split())
        assert "Z. Yan, D. Wu, J. Zhou and L. Hao" in text, page
        assert "Article ID 547539" in text, page


def test_no_wrong_seed_citation_anywhere():
    wrong = re.compile(r"Yan,\s+Wang|Wang\s+and\s+Shen")
    hits = [str(p.relative_to(ROOT)) for p in _text_files()
            if p.suffix in {".py", ".md", ".toml", ".html"} and p != Path(__file__).resolve()
            and wrong.search(p.read_text(encoding="utf-8", errors="replace"))]
    assert not hits, hits


def test_reproduction_report_cites_the_seed_paper(tmp_path):
    from auvsid.experiments.common import CaseResult
    from auvsid.experiments.reproduce import write_outputs

    metrics = {
        "case1": {"fit_percent": {"u": 99.0, "q": 98.0, "r": 97.0}},
        "case2": {"fit_percent": {"u": 95.0, "q": 94.0, "r": 93.0}},
        "case3": {"trajectory_error_m": {"mean_after_calibration": 2.0}},
    }
    cases = [CaseResult(name=k, title=f"Case {i}", metrics=v, methods={})
             for i, (k, v) in enumerate(metrics.items(), 1)]
    out = write_outputs(tmp_path, cases, {"quick": True, "seed": 0}, 1.0)
    assert out["targets_met"] == {"case1": True, "case2": True, "case3": True}
    html = " ".join((tmp_path / "report.html").read_text(encoding="utf-8").split())
    assert SEED_AUTHORS in html
    assert SEED_TITLE in html.replace("&quot;", '"')
    assert "Mathematical Problems in Engineering" in html
    assert "Article ID 547539" in html
    assert "Wang" not in html
