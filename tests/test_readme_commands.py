"""README.md opens with exactly two one-line set-up commands, and CI runs the test one verbatim."""

from __future__ import annotations

import os
import re
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
README = REPO_ROOT / "README.md"
CI_RUN = REPO_ROOT / ".ci" / "run"

FENCE = re.compile(r"^```[^\n]*\n(.*?)^```\s*$", re.M | re.S)


def top_section(text: str) -> str:
    """Everything between the title and the first ``##`` heading."""
    body = text.split("\n", 1)[1]
    return re.split(r"^## ", body, maxsplit=1, flags=re.M)[0]


def top_command_blocks() -> list[tuple[str, str]]:
    """(label, command) for each fenced block at the top; the label is the text just before it."""
    top = top_section(README.read_text())
    blocks, start = [], 0
    for match in FENCE.finditer(top):
        label = top[start:match.start()].strip().splitlines()[-1] if top[start:match.start()].strip() else ""
        blocks.append((label, match.group(1).strip()))
        start = match.end()
    return blocks


def test_readme_starts_with_title_then_two_labelled_one_line_commands() -> None:
    text = README.read_text()
    assert text.startswith("# ")
    blocks = top_command_blocks()
    assert len(blocks) == 2, blocks
    (start_label, start_cmd), (test_label, test_cmd) = blocks
    assert "start" in start_label.lower() and "service" in start_label.lower()
    assert "test" in test_label.lower()
    for command in (start_cmd, test_cmd):
        assert "\n" not in command, command
        assert command.startswith("python3 -m venv .venv && ")
    assert start_cmd.endswith("c2g-serve")
    assert "pytest" in test_cmd


def test_ci_runs_the_readme_test_command_verbatim() -> None:
    _, test_cmd = top_command_blocks()[1]
    ci_lines = [line.strip() for line in CI_RUN.read_text().splitlines()]
    assert test_cmd in ci_lines
    assert "set -euo pipefail" in ci_lines
    assert ci_lines[0].startswith("#!") and "bash" in ci_lines[0]
    assert os.access(CI_RUN, os.X_OK), ".ci/run must be executable"
