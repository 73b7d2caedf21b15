"""The repository stands alone: nothing in it points to files outside it."""

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
OUTSIDE = ("../shared", "shared/paper")


def test_nothing_points_outside_the_repository():
    files = [ROOT / "README.md", *[p for d in ("docs", "src", "benchmarks", "scripts", "tests")
                                   for p in (ROOT / d).rglob("*") if p.suffix in (".md", ".py", ".sh")]]
    files = [p for p in files if p.resolve() != Path(__file__).resolve() and "egg-info" not in str(p)]
    pointing = [f"{p.relative_to(ROOT)}: {needle}" for p in files for needle in OUTSIDE if needle in p.read_text()]
    assert not pointing, pointing
    assert (ROOT / "docs" / "PAPER_NOTES.md").is_file()
