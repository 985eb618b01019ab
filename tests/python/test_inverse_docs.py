"""The code blocks of docs/inverse.md's reconstruction and design sections run as written: each
```python block from the heading "Reconstruction" on is executed in order in one namespace (a
block's own asserts are its checks)."""
import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[2]


def blocks(after):
    text = (ROOT / "docs" / "inverse.md").read_text(encoding="utf-8")
    text = text[text.index(after):]
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def runnable(code):
    # API synopses (signatures over placeholders) are not examples: they are the blocks that
    # call with names the doc leaves to the reader.
    return not any(s in code for s in ("views, box, spacing, *", "dx, dy, center=c"))


def test_reconstruction_examples_run():
    code = [b for b in blocks("## Reconstruction") if runnable(b)]
    assert len(code) >= 2
    ns = {}
    for b in code:
        exec(compile(b, "docs/inverse.md", "exec"), ns)
