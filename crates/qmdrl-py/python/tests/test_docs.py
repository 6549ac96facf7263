"""The Python code blocks of README.md ("From Python") and docs/python.md run as written."""

from __future__ import annotations

import os
import re

import pytest

from conftest import REPO


def python_blocks(text: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def readme_section() -> str:
    text = (REPO / "README.md").read_text()
    start = text.index("## From Python")
    end = text.index("\n## ", start + 1)
    return text[start:end]


BLOCKS = [("README.md", b) for b in python_blocks(readme_section())] + [
    ("docs/python.md", b) for b in python_blocks((REPO / "docs" / "python.md").read_text())
]


def test_the_pages_have_code_blocks():
    assert sum(1 for page, _ in BLOCKS if page == "README.md") == 1
    assert sum(1 for page, _ in BLOCKS if page == "docs/python.md") == 7


@pytest.mark.parametrize("page,code", BLOCKS, ids=[f"{p}#{i}" for i, (p, _) in enumerate(BLOCKS)])
def test_code_block_runs(page, code, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # runs/ folders go to a temporary directory
    namespace = {"__name__": "__doc_example__"}
    exec(compile(code, f"{page} code block", "exec"), namespace)
    if page == "README.md":
        assert 0.0 <= float(capsys.readouterr().out.strip()) <= 1.0  # the printed support rate
        assert namespace["summary"]["epochs"] == 50
        assert os.path.isfile(tmp_path / "runs" / "py-nominal" / "summary.json")
