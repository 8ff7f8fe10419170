"""The examples in the user docs run, so they cannot rot.

A page opts in with the comment ``<!-- doc-test -->`` (anywhere in it). Then every fenced block whose info string
starts with ``bash`` or ``python`` runs, in page order, unless the info string holds ``no-test``:

- ``bash`` blocks with ``bash -e -o pipefail`` (curl, and python3 for JSON glue), ``python`` blocks with this
  interpreter; the working folder is one temporary folder per page, so a block may read what an earlier one wrote,
  with ``model_store`` linked to the repository's (so a block reads as if run from the repository root);
  ``PATH`` starts with this environment's ``bin`` (``python3``, ``c2g-client``);
- against a real ``c2g-serve`` on a free port: the docs say ``http://127.0.0.1:8000`` (and ``ws://``), which is
  rewritten to the test server's address; ``server=keyed`` runs a block against a server with
  ``C2G_API_KEY=secret``, otherwise the server has default settings;
- each must exit 0; a block followed (blank lines apart) by a fenced ``json output`` or ``text output`` block must
  print that. ``json output``: stdout parsed as one JSON document and compared with the block, where the string
  ``"..."`` matches any value, a list ending in ``"..."`` matches any list that starts with the items before it, a
  key ``"..."`` lets the object have other keys, a string containing ``...`` matches with ``...`` as a wildcard,
  and numbers match to a relative 1e-6. ``text output``: line for line, where ``...`` matches any text (line
  breaks included, or nothing); carriage returns (HTTP headers from ``curl -i``) and trailing spaces are dropped.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.service.app.conftest import RunningServer, child_env

REPO_ROOT = Path(__file__).resolve().parents[2]
DOCS = REPO_ROOT / "docs"
MARKER = "<!-- doc-test -->"
USER_PAGES = ("quickstart.md", "api.md", "deployment.md", "how-it-works.md")
DOC_URL = "127.0.0.1:8000"
RUNNABLE = ("bash", "python")
TOKENS = {"no-test", "output", "server=keyed"}
BLOCK_TIMEOUT_S = 60.0
WILDCARD = "..."
FENCE = re.compile(r"^```(?P<info>[^`]*)$")


@dataclass(frozen=True)
class Fence:
    """One fenced block: ``line`` (1-based, of the opening fence), language, info tokens, body, closing line."""

    line: int
    language: str
    tokens: frozenset[str]
    body: str
    end: int


@dataclass(frozen=True)
class Example:
    page: str
    line: int
    language: str
    code: str
    server: str  # "default" or "keyed"
    expected: Fence | None

    @property
    def id(self) -> str:
        return f"{self.page}:{self.line}"


def fences(text: str) -> list[Fence]:
    """Every top-level fenced block of a Markdown text, in order."""
    lines = text.splitlines()
    found, i = [], 0
    while i < len(lines):
        match = FENCE.match(lines[i])
        if match is None:
            i += 1
            continue
        words = match.group("info").split()
        start = i
        i += 1
        while i < len(lines) and lines[i].rstrip() != "```":
            i += 1
        if i == len(lines):
            raise AssertionError(f"unclosed fence at line {start + 1}")
        found.append(Fence(start + 1, words[0] if words else "", frozenset(words[1:]),
                           "\n".join(lines[start + 1:i]) + "\n", i + 1))
        i += 1
    return found


def page_examples(page: Path) -> list[Example]:
    """The runnable examples of one opted-in page, each with the output block that follows it, if any."""
    text = page.read_text()
    lines = text.splitlines()
    blocks = fences(text)
    examples = []
    for index, block in enumerate(blocks):
        if block.language not in RUNNABLE or "no-test" in block.tokens:
            continue
        unknown = block.tokens - TOKENS
        assert not unknown, f"{page.name}:{block.line}: unknown fence tokens {sorted(unknown)}; expected {TOKENS}"
        following = blocks[index + 1] if index + 1 < len(blocks) else None
        expected = None
        if (following is not None and "output" in following.tokens
                and not "".join(lines[block.end:following.line - 1]).strip()):
            assert following.language in ("json", "text"), (
                f"{page.name}:{following.line}: an output block is 'json output' or 'text output'")
            expected = following
        server = "keyed" if "server=keyed" in block.tokens else "default"
        examples.append(Example(page.name, block.line, block.language, block.body, server, expected))
    return examples


def opted_in_pages() -> list[Path]:
    return sorted(p for p in DOCS.glob("*.md") if MARKER in p.read_text())


def all_examples() -> list[Example]:
    return [example for page in opted_in_pages() for example in page_examples(page)]


def json_mismatch(expected, actual, where: str = "$") -> str | None:
    """Where ``actual`` differs from ``expected`` (with the wildcards of this module's docstring), or None."""
    if expected == WILDCARD:
        return None
    if isinstance(expected, dict):
        if not isinstance(actual, dict):
            return f"{where}: expected an object, got {actual!r:.200}"
        keys = set(expected) - {WILDCARD}
        missing = keys - set(actual)
        if missing:
            return f"{where}: missing keys {sorted(missing)}"
        extra = set(actual) - keys
        if extra and WILDCARD not in expected:
            return f"{where}: unexpected keys {sorted(extra)} (add \"...\": \"...\" to allow others)"
        for key in sorted(keys):
            if (found := json_mismatch(expected[key], actual[key], f"{where}.{key}")) is not None:
                return found
        return None
    if isinstance(expected, list):
        if not isinstance(actual, list):
            return f"{where}: expected a list, got {actual!r:.200}"
        open_ended = bool(expected) and expected[-1] == WILDCARD
        items = expected[:-1] if open_ended else expected
        if len(actual) < len(items) or (not open_ended and len(actual) != len(items)):
            return f"{where}: expected {len(items)}{'+' if open_ended else ''} items, got {len(actual)}"
        for i, item in enumerate(items):
            if (found := json_mismatch(item, actual[i], f"{where}[{i}]")) is not None:
                return found
        return None
    if isinstance(expected, bool) or expected is None:
        return None if actual is expected else f"{where}: expected {expected!r}, got {actual!r:.200}"
    if isinstance(expected, int | float):
        ok = isinstance(actual, int | float) and not isinstance(actual, bool) and math.isclose(
            expected, actual, rel_tol=1e-6, abs_tol=1e-9)
        return None if ok else f"{where}: expected {expected!r}, got {actual!r:.200}"
    if isinstance(expected, str) and WILDCARD in expected:
        pattern = ".*".join(re.escape(part) for part in expected.split(WILDCARD))
        ok = isinstance(actual, str) and re.fullmatch(pattern, actual, re.S) is not None
        return None if ok else f"{where}: expected {expected!r}, got {actual!r:.200}"
    return None if expected == actual else f"{where}: expected {expected!r}, got {actual!r:.200}"


def output_mismatch(expected: Fence, stdout: str, address: str) -> str | None:
    want = expected.body.replace(DOC_URL, address)
    if expected.language == "json":
        try:
            actual = json.loads(stdout)
        except json.JSONDecodeError as error:
            return f"stdout is not one JSON document ({error}):\n{stdout[:2000]}"
        return json_mismatch(json.loads(want), actual)
    if text_matches(want, stdout):
        return None
    return f"expected:\n{want}\ngot:\n{stdout}"


def _clean(text: str) -> str:
    return "\n".join(line.rstrip() for line in text.replace("\r", "").strip("\n").splitlines())


def text_matches(expected: str, actual: str) -> bool:
    """Whether ``actual`` is ``expected`` with each ``...`` standing for any text (maybe none, maybe lines)."""
    pattern = "(?s:.*)".join(re.escape(part) for part in _clean(expected).split(WILDCARD))
    return re.fullmatch(pattern, _clean(actual)) is not None


def run_example(example: Example, server: RunningServer, workdir: Path) -> subprocess.CompletedProcess:
    if example.language == "bash":
        assert shutil.which("curl"), "the docs' bash examples need curl on PATH (apt-get install curl)"
    address = server.base_url.removeprefix("http://")
    code = example.code.replace(DOC_URL, address)
    env = child_env()
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    command = ["bash", "-e", "-o", "pipefail", "-c", code] if example.language == "bash" else [
        sys.executable, "-c", code]
    return subprocess.run(command, cwd=workdir, env=env, capture_output=True, text=True,
                          timeout=BLOCK_TIMEOUT_S, stdin=subprocess.DEVNULL)


EXAMPLES = all_examples()
_WORKDIRS: dict[str, Path] = {}


@pytest.mark.parametrize("example", [pytest.param(e, id=e.id, marks=pytest.mark.xdist_group(f"docs-{e.page}"))
                                     for e in EXAMPLES])  # a page's examples build on each other: one process
def test_doc_example_runs(example: Example, request: pytest.FixtureRequest,
                          tmp_path_factory: pytest.TempPathFactory) -> None:
    server: RunningServer = request.getfixturevalue("keyed_server" if example.server == "keyed" else "docs_server")
    if example.page not in _WORKDIRS:
        workdir = tmp_path_factory.mktemp(example.page.removesuffix(".md"))
        (workdir / "model_store").symlink_to(REPO_ROOT / "model_store", target_is_directory=True)
        _WORKDIRS[example.page] = workdir
    done = run_example(example, server, _WORKDIRS[example.page])
    report = f"{example.id} ({example.language}) exited {done.returncode}\n--- stdout\n{done.stdout[-4000:]}\n" \
             f"--- stderr\n{done.stderr[-4000:]}"
    assert done.returncode == 0, report
    if example.expected is not None:
        mismatch = output_mismatch(example.expected, done.stdout, server.base_url.removeprefix("http://"))
        assert mismatch is None, f"{example.id}: output differs from the block at line {example.expected.line}: " \
                                 f"{mismatch}\n{report}"


def test_user_pages_opt_in_and_have_examples() -> None:
    pages = {p.name for p in opted_in_pages()}
    for name in USER_PAGES:
        assert name in pages, f"docs/{name} lacks {MARKER}"
        assert any(e.page == name for e in EXAMPLES), f"docs/{name} has no runnable example"


def readme_setup_commands() -> list[str]:
    """The fenced commands between README.md's title and its first ``##`` heading."""
    top = re.split(r"^## ", (REPO_ROOT / "README.md").read_text().split("\n", 1)[1], maxsplit=1, flags=re.M)[0]
    return [block.body.strip() for block in fences(top)]


def test_quickstart_setup_commands_are_the_readmes() -> None:
    quickstart = [b.body.strip() for b in fences((DOCS / "quickstart.md").read_text()) if b.language == "bash"]
    setup = readme_setup_commands()
    assert len(setup) == 2, setup
    assert quickstart[:2] == setup, "the first two bash blocks of docs/quickstart.md must be README.md's set-up " \
                                    "commands, verbatim"


LINK = re.compile(r"!?\[[^\]]*\]\((?P<target>[^)\s]+)\)")


@pytest.mark.parametrize("name", USER_PAGES)
def test_relative_links_resolve(name: str) -> None:
    page = DOCS / name
    text = re.sub(r"^```.*?^```", "", page.read_text(), flags=re.M | re.S)
    for match in LINK.finditer(text):
        target = match.group("target")
        if re.match(r"[a-z]+://|mailto:|#", target):
            continue
        path = (page.parent / target.split("#", 1)[0]).resolve()
        assert path.exists(), f"docs/{name}: link {target!r} points at nothing"


def test_json_wildcards() -> None:
    assert json_mismatch({"a": 1, "...": "..."}, {"a": 1.0000000001, "b": 2}) is None
    assert json_mismatch({"a": 1}, {"a": 1, "b": 2}) is not None
    assert json_mismatch([1, "..."], [1, 2, 3]) is None
    assert json_mismatch([1, "..."], []) is not None
    assert json_mismatch([1], [1, 2]) is not None
    assert json_mismatch("unknown robot ...", "unknown robot 'ur5'") is None
    assert json_mismatch("...", {"anything": []}) is None
    assert json_mismatch(True, 1) is not None


def test_text_wildcards() -> None:
    assert text_matches("HTTP/1.1 401\n...\nbody", "HTTP/1.1 401\r\ndate: x\r\n\r\nbody\n")
    assert text_matches("a\n...\nb", "a\n\nb")
    assert text_matches("took ... s", "took 1.5 s")
    assert not text_matches("took ... s", "took 1.5 ms")
    assert not text_matches("a\nb", "a\nb\nc")
