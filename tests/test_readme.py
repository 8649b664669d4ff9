"""The README is a front door (issue: <= 250 lines): it starts with exactly the two
commands, and every document it links exists."""
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_readme_front_door():
    txt = (ROOT / "README.md").read_text()
    assert len(txt.splitlines()) <= 250
    block = re.search(r"```sh\n(.*?)```", txt, re.S).group(1).strip().splitlines()
    assert [ln.split()[0:2] for ln in block] == [["make", "run"], ["make", "test"]]
    links = re.findall(r"\]\(([^)#]+\.md)\)", txt)
    assert links and all((ROOT / p).is_file() for p in links), [p for p in links if not (ROOT / p).is_file()]


def test_results_documents_say_how_to_regenerate():
    for p in sorted((ROOT / "docs" / "results").glob("*.md")):
        assert "Regenerate" in p.read_text()[:800], p.name
