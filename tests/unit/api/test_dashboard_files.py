"""The dashboard's files as they are kept: libraries pinned exactly and locked, the page loading
only what the API serves from web/public, what the API checks for being what web/vendor.mjs
copies, and the README's screenshot."""

from __future__ import annotations

import json
import re

from services.api import routes_web
from tests.support.paths import ROOT

WEB = ROOT / "web"
IMPORT = re.compile(r"""^\s*(?:import|export)\b[^;]*?\bfrom\s*["']([^"']+)["']""", re.M)


def test_the_libraries_are_pinned_and_locked():
    package = json.loads((WEB / "package.json").read_text())
    lock = json.loads((WEB / "package-lock.json").read_text())
    assert package["dependencies"], "no libraries?"
    for name, version in package["dependencies"].items():
        assert re.fullmatch(r"\d+\.\d+\.\d+", version), f"{name}: {version!r} is not an exact version"
        locked = lock["packages"][f"node_modules/{name}"]
        assert locked["version"] == version and locked["integrity"].startswith("sha512-")
    vendor = (WEB / "vendor.mjs").read_text()
    for name in package["dependencies"]:
        assert f'"{name}"' in vendor or f"{name}:" in vendor, f"vendor.mjs does not copy {name}"


def test_the_page_loads_only_what_the_api_serves():
    index = (WEB / "public" / "index.html").read_text()
    refs = re.findall(r"""(?:src|href)=["']([^"'#]+)["']""", index)
    assert refs and all(r.startswith("/ui/") or r == "/docs" for r in refs), refs
    assert "http://" not in index and "https://" not in index
    for module in (WEB / "public" / "js").glob("*.js"):
        for target in IMPORT.findall(module.read_text()):
            assert target.startswith(("./", "/ui/vendor/")), f"{module.name} imports {target}"


def test_what_the_api_checks_for_is_what_vendor_copies():
    vendor = (WEB / "vendor.mjs").read_text()
    for path in routes_web.VENDORED:
        folder, name = path.removeprefix("vendor/").split("/", 1)
        assert f'folder: "{folder}"' in vendor and (name in vendor or name.endswith(".js")), path


def test_the_readme_shows_the_dashboard():
    assert (ROOT / "docs" / "dashboard.png").stat().st_size > 50_000
    assert "docs/dashboard.png" in (ROOT / "README.md").read_text()


def test_the_page_modules_import_one_way():
    """No import cycle among the dashboard's modules (the pages reach navigation through
    nav.js, never the shell that imports them)."""
    js = WEB / "public" / "js"
    graph = {m.name: {t.removeprefix("./") for t in IMPORT.findall(m.read_text()) if t.startswith("./")}
             for m in js.glob("*.js")}
    assert "app.js" in graph and all(t in graph for ts in graph.values() for t in ts), graph
    done: set[str] = set()

    def visit(name: str, path: tuple[str, ...]) -> None:
        assert name not in path, f"import cycle: {' -> '.join((*path, name))}"
        if name in done:
            return
        for target in sorted(graph[name]):
            visit(target, (*path, name))
        done.add(name)

    for name in sorted(graph):
        visit(name, ())
    assert not any("app.js" in targets for targets in graph.values())
