"""Runs every Python block of docs/api.md and docs/training.md, from the repository root, in a
fresh namespace."""

import re
import textwrap
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
API_DOC = REPO_ROOT / "docs" / "api.md"
TESTED_DOCS = (API_DOC, REPO_ROOT / "docs" / "training.md")
# (document, code): blocks may be indented inside a list item.
BLOCKS = [
    (doc, textwrap.dedent(block))
    for doc in TESTED_DOCS
    for _, block in re.findall(r"^( *)```python\n(.*?)^\1```", doc.read_text(), flags=re.M | re.S)
]


def test_doc_has_examples():
    assert len(BLOCKS) >= 5


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_doc_example_runs(index, monkeypatch, tmp_path):
    monkeypatch.chdir(REPO_ROOT)
    outputs = REPO_ROOT / "outputs"
    outputs.mkdir(exist_ok=True)
    doc, code = BLOCKS[index]
    exec(compile(code, f"{doc}:block{index}", "exec"), {})
