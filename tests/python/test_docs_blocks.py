"""Every ```python block of docs/python.md, docs/paraview.md and docs/flow-imaging.md runs as
written, on its own.

The convention (stated in docs/python.md): a block runs from the top of the checkout, reading
data/, plugins/ and build/ (build/bin/grin) there and writing only into out/. Here each block runs
in a fresh namespace in an empty temporary directory where data/, plugins/ and build/ are links to
the checkout's, so that nothing it writes lands in the repository. Blocks that import
paraview.simple run in ParaView's pvpython, through scripts/pv (which finds pvpython, sets its
Python path and gives it an X server when there is no display); without pvpython they are
skipped, saying so. A failing block fails with its file and line: the code is compiled with the
document's line numbers.
"""
import os
import pathlib
import re
import shutil
import subprocess
import sys
import textwrap
import traceback

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
DOCS = ("docs/python.md", "docs/paraview.md", "docs/flow-imaging.md")
LINKED = ("data", "plugins", "build")


def python_blocks(doc):
    """(first code line, code) of each ```python block, dedented by its fence's indent."""
    lines = (ROOT / doc).read_text(encoding="utf-8").splitlines()
    out, i = [], 0
    while i < len(lines):
        m = re.match(r"^(\s*)```python\s*$", lines[i])
        if not m:
            i += 1
            continue
        indent, start, body = len(m.group(1)), i + 2, []
        i += 1
        while i < len(lines) and not re.match(r"^\s*```\s*$", lines[i]):
            body.append(lines[i][indent:] if lines[i][:indent].strip() == "" else lines[i])
            i += 1
        if i == len(lines):
            raise AssertionError(f"{doc}:{start - 1}: ```python block without its closing fence")
        out.append((start, textwrap.dedent("\n".join(body)) + "\n"))
        i += 1
    return out


BLOCKS = [(doc, line, code) for doc in DOCS for line, code in python_blocks(doc)]


def needs_paraview(code):
    return "paraview.simple" in code


def params(which):
    return [pytest.param(doc, line, code, id=f"{doc}:{line}") for doc, line, code in BLOCKS if which(code)]


def workdir(tmp_path):
    for name in LINKED:
        (tmp_path / name).symlink_to(ROOT / name, target_is_directory=True)
    return tmp_path


def test_the_docs_have_python_blocks():
    per_doc = {doc: sum(1 for d, _, _ in BLOCKS if d == doc) for doc in DOCS}
    assert per_doc["docs/python.md"] >= 8, per_doc
    assert per_doc["docs/paraview.md"] >= 2, per_doc
    # A block is runnable as written: no elided arguments left for the reader to fill in.
    for doc, line, code in BLOCKS:
        bare = re.sub(r"#.*", "", code)
        assert not re.search(r"(\.\.\.|…)", bare), f"{doc}:{line}: a placeholder (...) in a block"


@pytest.mark.parametrize("doc,line,code", params(lambda code: not needs_paraview(code)))
def test_python_block_runs(doc, line, code, tmp_path, monkeypatch):
    monkeypatch.chdir(workdir(tmp_path))
    # Compiled with the document's own line numbers: a traceback points into the doc.
    compiled = compile("\n" * (line - 1) + code, str(ROOT / doc), "exec")
    try:
        exec(compiled, {"__name__": "__main__"})
    except Exception:
        pytest.fail(f"{doc}:{line}: the block fails as written:\n{traceback.format_exc()}",
                    pytrace=False)


def pvpython():
    found = shutil.which("pvpython") or ROOT / ".paraview" / "usr" / "bin" / "pvpython"
    return found if os.path.exists(found) else None


def missing(reason):
    """A ParaView block whose prerequisite is absent fails: scripts/setup, which scripts/test
    runs first, provides both pvpython and build/python/grin, so their absence is a broken setup,
    not a machine without ParaView."""
    pytest.fail(reason + " (scripts/setup provides it: run it, or scripts/test)", pytrace=False)


@pytest.mark.parametrize("doc,line,code", params(needs_paraview))
def test_paraview_block_runs(doc, line, code, tmp_path):
    if pvpython() is None:
        missing("no pvpython (system-wide or unpacked into .paraview/ by scripts/setup): "
                "the ParaView blocks need ParaView's Python")
    if not (ROOT / "build" / "python" / "grin").is_dir():
        missing("build/python/grin is missing: the plugin imports the compiled module from there")
    work = workdir(tmp_path)
    script = work / "block.py"
    script.write_text("\n" * (line - 1) + code, encoding="utf-8")
    env = dict(os.environ, GRIN_BUILD_DIR=str(ROOT / "build"))
    run = subprocess.run([str(ROOT / "scripts" / "pv"), "pvpython", str(script)], cwd=work, env=env,
                         capture_output=True, text=True, timeout=300)
    if run.returncode != 0:
        # ParaView's crash handler prints a stack of addresses: keep the lines that say something.
        said = "\n".join(t for t in (run.stdout + run.stderr).splitlines()
                         if not re.match(r"^\W*\d+\s+0x[0-9a-f]+ ", t))
        pytest.fail(f"{doc}:{line}: the block fails as written in pvpython (exit {run.returncode}; "
                    f"line numbers of block.py are the doc's):\n{said[-4000:]}", pytrace=False)
    # A render view needs an X server (scripts/pv gives it one): the screenshot is an image.
    for png in re.findall(r'SaveScreenshot\("([^"]+)"', code):
        assert (work / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", f"{doc}:{line}: {png} is no PNG"
