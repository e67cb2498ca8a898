"""mkdocs hook: the gallery of executed examples.

Every ``examples/gallery/*.py`` script is run at build time, in a fresh Python process (the
interpreter running mkdocs, ``PYTHONPATH`` = ``src``, Matplotlib's Agg backend), in a temporary
folder of its own; the page ``gallery/<name>.md`` shows the script's docstring (Markdown, its
first line the title), its source, what it printed and every PNG it wrote.  A script that fails
fails the build, with its last lines of output.  ``gallery/index.md`` lists the examples, and
the "Gallery" entry of the nav becomes a section with one page per script.

Under ``mkdocs serve`` a rebuild reuses a script's last run while neither the script nor any of
rfpt's sources changed (``mkdocs build`` always runs every script).

Scripts run, and are listed, in the order of their file names (``01_...``, ``02_...``).  To add
an example, drop a script into ``examples/gallery/``: a module docstring starting with
``# Title``, figures saved with ``savefig("name.png")`` into the current folder.  Scripts that
start worker processes (Dask) keep their code under ``if __name__ == "__main__":``.
"""

from __future__ import annotations

import ast
import logging
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mkdocs.exceptions import PluginError
from mkdocs.structure.files import File
from mkdocs.structure.nav import Section

ROOT = Path(__file__).resolve().parents[2]
GALLERY = ROOT / "examples" / "gallery"
TIMEOUT_S = 600
log = logging.getLogger("mkdocs.hooks.gallery")

_examples: list[dict] = []
_serving = False
_cache: dict[Path, tuple[str, str, dict[str, bytes], float]] = {}


def _sources_key(script: Path) -> str:
    """What a run depends on: the script and rfpt's sources (sizes and modification times)."""
    parts = [script.read_text(encoding="utf-8")]
    for p in sorted((ROOT / "src" / "rfpt").rglob("*")):
        if p.is_file() and p.suffix in (".py", ".toml"):
            st = p.stat()
            parts.append(f"{p}:{st.st_size}:{st.st_mtime_ns}")
    return "\n".join(parts)


def on_startup(command, dirty):
    """Remember whether this is ``mkdocs serve`` (rebuilds may reuse unchanged runs)."""
    global _serving
    _serving = command == "serve"


def _split_docstring(source: str, path: Path) -> tuple[str, str]:
    """(docstring, source without it)."""
    tree = ast.parse(source, filename=str(path))
    doc = ast.get_docstring(tree, clean=True)
    if not doc:
        raise PluginError(f"gallery: {path.name} has no module docstring (its page's text)")
    body = tree.body[0]
    lines = source.splitlines()
    rest = "\n".join(lines[body.end_lineno:]).strip("\n")
    return doc, rest


def _run(script: Path, folder: Path) -> tuple[str, float]:
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONHASHSEED="0",
               PYTHONPATH=os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]))
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, str(script)], cwd=folder, env=env,
                              capture_output=True, text=True, timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        raise PluginError(f"gallery: {script.name} ran longer than {TIMEOUT_S} s") from None
    seconds = time.perf_counter() - t0
    if proc.returncode != 0:
        tail = "\n".join((proc.stdout + proc.stderr).strip().splitlines()[-15:])
        raise PluginError(f"gallery: {script.name} failed (exit {proc.returncode}):\n{tail}")
    return proc.stdout, seconds


def _page(name: str, doc: str, code: str, output: str, figures: list[str],
          seconds: float) -> str:
    parts = [doc, "", f"*Executed when this site was built ({seconds:.1f} s). Source: "
             f"`examples/gallery/{name}.py`; run it yourself with `python "
             f"examples/gallery/{name}.py`.*", "", "```python", code, "```", ""]
    if output.strip():
        parts += ["Output:", "", "```text", output.rstrip(), "```", ""]
    for fig in figures:
        parts += [f"![{fig}]({name}/{fig})", ""]
    return "\n".join(parts)


def _title(doc: str, name: str) -> str:
    first = doc.splitlines()[0].strip()
    return first.lstrip("#").strip() if first.startswith("#") else name


def on_files(files, config):
    """Run the scripts and add their pages, figures and the gallery index to the site."""
    _examples.clear()
    scripts = sorted(GALLERY.glob("*.py"))
    with tempfile.TemporaryDirectory(prefix="rfpt-gallery-") as tmp:
        for script in scripts:
            name = script.stem
            doc, code = _split_docstring(script.read_text(encoding="utf-8"), script)
            key = _sources_key(script)
            cached = _cache.get(script) if _serving else None
            if cached is not None and cached[0] == key:
                _, output, figures_bytes, seconds = cached
                log.info("gallery: %s unchanged, its last run reused", script.name)
            else:
                folder = Path(tmp) / name
                folder.mkdir()
                output, seconds = _run(script, folder)
                log.info("gallery: %s ran in %.1f s", script.name, seconds)
                figures_bytes = {p.name: p.read_bytes() for p in sorted(folder.glob("*.png"))}
                _cache[script] = (key, output, figures_bytes, seconds)
            figures = sorted(figures_bytes)
            for fig in figures:
                files.append(File.generated(config, f"gallery/{name}/{fig}",
                                            content=figures_bytes[fig]))
            files.append(File.generated(config, f"gallery/{name}.md",
                                        content=_page(name, doc, code, output, figures,
                                                      seconds)))
            summary = doc.split("\n\n", 1)[1].strip().split("\n\n")[0] if "\n\n" in doc else ""
            _examples.append({"name": name, "title": _title(doc, name), "summary": summary,
                              "seconds": seconds})
    index = ["# Gallery", "",
             "Short scripts, each executed when the site is built: what you read below each "
             "one is what it printed and drew on that run. They are in `examples/gallery/`.",
             ""]
    for ex in _examples:
        index += [f"## [{ex['title']}]({ex['name']}.md)", "", ex["summary"].replace("\n", " "),
                  ""]
    files.append(File.generated(config, "gallery/index.md", content="\n".join(index)))
    return files


def on_nav(nav, config, files):
    """Turn the nav's "gallery/index.md" entry into a section with one page per example."""
    for i, item in enumerate(nav.items):
        file = getattr(item, "file", None)
        if file is None or file.src_uri != "gallery/index.md":
            continue
        pages = [files.get_file_from_path(f"gallery/{ex['name']}.md").page for ex in _examples]
        for page in pages:
            if page in nav.pages:
                nav.pages.remove(page)
        section = Section(item.title or "Gallery", [item, *pages])
        for child in section.children:
            child.parent = section
        nav.items[i] = section
        start = nav.pages.index(item) + 1
        nav.pages[start:start] = pages
        for a, b in zip(nav.pages, nav.pages[1:], strict=False):
            a.next_page, b.previous_page = b, a
        break
    return nav
