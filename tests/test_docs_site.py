"""The documentation site: ``mkdocs build --strict`` passes (the gallery's scripts really run
during the build), and every public name appears in the API reference."""

from __future__ import annotations

import importlib
import importlib.util
import os
import re
import subprocess
import sys
import types
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: API reference pages: package -> page in the built site.
API_PAGES = {"rfpt": "api/index.html"} | {
    f"rfpt.{m}": f"api/{m}/index.html"
    for m in ("blocks", "controllers", "plants", "sim", "experiments", "analysis", "sweep",
              "compare", "faults", "export", "app", "tune", "robots", "pil", "calibrate",
              "trajectories", "logs", "identify")}


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    for tool in ("mkdocs", "material", "mkdocstrings", "mkdocstrings_handlers.python"):
        if importlib.util.find_spec(tool.split(".")[0]) is None or (
                "." in tool and importlib.util.find_spec(tool) is None):
            pytest.fail(f"{tool} is missing: the docs site needs the `docs` extra "
                        f"(pip install -e '.[docs]')", pytrace=False)
    out = tmp_path_factory.mktemp("site")
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1",
               PYTHONPATH=os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(out)],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    if proc.returncode != 0:
        tail = "\n".join((proc.stdout + proc.stderr).strip().splitlines()[-30:])
        pytest.fail(f"mkdocs build --strict failed (exit {proc.returncode}):\n{tail}",
                    pytrace=False)
    return out


def _ids(site: Path, package: str) -> set[str]:
    return set(re.findall(r'id="([^"]+)"', (site / API_PAGES[package]).read_text("utf-8")))


def _is_module(package: str, name: str) -> bool:
    return isinstance(getattr(importlib.import_module(package), name), types.ModuleType)


def test_every_public_name_is_in_the_api_reference(site):
    missing = []
    for package in API_PAGES:
        ids = _ids(site, package)
        assert package in ids, f"{API_PAGES[package]} does not document {package}"
        for name in importlib.import_module(package).__all__:
            target = f"{package}.{name}"
            # a sub-package is documented on its own page, everything else on the package's
            found = target in _ids(site, target) if _is_module(package, name) else target in ids
            if not found:
                missing.append(target)
    assert not missing, f"public names missing from the API reference: {missing}"


def test_the_api_reference_reads_as_written(site):
    """No Sphinx role shows as literal text (the docstrings use plain backticks), and no
    internal member is listed beside the public names."""
    raw, internal = [], []
    for package, page in API_PAGES.items():
        text = re.sub(r"<[^>]+>", "", (site / page).read_text("utf-8"))
        raw += [f"{page}: {m}" for m in re.findall(r":(?:class|func|meth|mod|attr|obj):`", text)]
        internal += [i for i in _ids(site, package)
                     if i.rsplit(".", 1)[-1] in ("__post_init__", "state_size", "_state_size")]
    assert not raw, raw[:10]
    assert not internal, internal[:10]


def test_every_public_subpackage_has_a_page():
    import rfpt

    subpackages = {f"rfpt.{n}" for n in rfpt.__all__ if _is_module("rfpt", n)}
    subpackages |= {f"rfpt.{p.name}" for p in (ROOT / "src" / "rfpt").iterdir()
                    if (p / "__init__.py").exists() and not p.name.startswith("_")
                    and hasattr(importlib.import_module(f"rfpt.{p.name}"), "__all__")}
    assert subpackages <= set(API_PAGES), sorted(subpackages - set(API_PAGES))
    nav = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    for page in API_PAGES.values():
        assert page.replace("/index.html", ".md").replace("api.md", "api/index.md") in nav


def test_gallery_pages_were_executed(site):
    scripts = sorted((ROOT / "examples" / "gallery").glob("*.py"))
    assert len(scripts) >= 4
    index = (site / "gallery" / "index.html").read_text(encoding="utf-8")
    for script in scripts:
        page = site / "gallery" / script.stem / "index.html"
        html = page.read_text(encoding="utf-8")
        assert "Executed when this site was built" in html and f'href="{script.stem}/"' in index
        assert "Output:" in html, f"{script.name} printed nothing"
        for img in re.findall(r'<img[^>]+src="([^"]+\.png)"', html):
            assert (page.parent / img).stat().st_size > 5000, img
    vdp = (site / "gallery" / "01_vdp_paper" / "index.html").read_text(encoding="utf-8")
    import rfpt

    m = rfpt.load_scenario("vdp_double_compartment_noisy").simulate().metrics()
    assert f"steady-state max |e| {m.steady_state_max_error:.4f} m" in vdp
    fw = (site / "gallery" / "04_firmware_export" / "index.html").read_text(encoding="utf-8")
    assert "cycles replayed in C (double)" in fw
