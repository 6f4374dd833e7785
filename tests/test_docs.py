"""The docs site: `bash scripts/docs` builds it (mkdocs --strict, rustdoc with warnings as
errors), every link and anchor in it resolves, and every public name of pneumarm is there
with its docstring."""

import importlib
import inspect
import pkgutil
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest
from artefacts import build

import pneumarm


class _Page(HTMLParser):
    """The ids (anchors) a page defines and the links it makes."""

    def __init__(self):
        super().__init__()
        self.ids: set[str] = set()
        self.links: list[str] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for key in ("id", "name") if tag == "a" else ("id",):
            if a.get(key):
                self.ids.add(a[key])
        if tag in ("a", "link") and a.get("href"):
            self.links.append(a["href"])
        if tag in ("img", "script") and a.get("src"):
            self.links.append(a["src"])


def _parse(path: Path) -> _Page:
    page = _Page()
    page.feed(path.read_text(encoding="utf-8", errors="replace"))
    return page


def broken_links(site: Path) -> list[str]:
    """Every internal link of the site's HTML pages whose file or anchor does not exist, as
    ``page -> href``. External links are not followed; rustdoc's source-line anchors
    (``#12-34``, resolved by its script) are only checked to be line numbers."""
    pages: dict[Path, _Page] = {}

    def page(path: Path) -> _Page:
        if path not in pages:
            pages[path] = _parse(path)
        return pages[path]

    broken = []
    for html in sorted(site.rglob("*.html")):
        if html == site / "404.html":   # mkdocs' not-found page links from the server's root
            continue
        for href in page(html).links:
            parts = urlsplit(href)
            if parts.scheme or parts.netloc or href.startswith(("javascript:", "mailto:")):
                continue
            target = html if not parts.path else (html.parent / unquote(parts.path)).resolve()
            if target.is_dir():
                target = target / "index.html"
            if not target.is_file() or not target.resolve().is_relative_to(site.resolve()):
                broken.append(f"{html.relative_to(site)} -> {href}")
                continue
            anchor = parts.fragment
            if not anchor or target.suffix != ".html":
                continue
            if "/src/" in target.as_posix() and all(p.isdigit() for p in anchor.split("-")):
                continue
            if not {anchor, unquote(anchor)} & page(target).ids:   # rustdoc's ids stay percent-encoded
                broken.append(f"{html.relative_to(site)} -> {href}")
    return broken


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    return build("docs", tmp_path_factory.mktemp("site"))


def test_the_site_has_every_page(site):
    for page in ("index.html", "design/index.html", "testing/index.html", "benchmarks/index.html",
                 "describing-an-arm/index.html", "identification/index.html", "api/python/index.html",
                 "api/rust/index.html", "rust/pneumarm_core/index.html",
                 "rust/pneumarm_core/control/npsmc/index.html"):
        assert (site / page).is_file(), page
    home = (site / "index.html").read_text()
    assert "Quick start" in home and 'href="describing-an-arm/"' in home   # README, its docs/ link rewritten


def test_no_link_or_anchor_in_the_site_is_broken(site):
    assert broken_links(site) == []


def test_the_link_check_finds_a_broken_link_and_a_broken_anchor(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "index.html").write_text('<h2 id="here">x</h2><a href="a/">ok</a><a href="#here">ok</a>'
                                         '<a href="missing.html">no</a><a href="a/#nowhere">no</a>'
                                         '<a href="https://example.org/x">external</a>')
    (tmp_path / "a" / "index.html").write_text('<a href="../index.html#here">ok</a>')
    assert broken_links(tmp_path) == ["index.html -> missing.html", "index.html -> a/#nowhere"]


def _public_modules() -> list[str]:
    names = ["pneumarm"]
    for info in pkgutil.walk_packages(pneumarm.__path__, "pneumarm."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            names.append(info.name)
    return names


def _public_names() -> list[tuple[str, object]]:
    """(anchor, object): each public module, the names of ``pneumarm.__all__`` and their public
    methods and properties, and each public function and class defined in a public module."""
    out = []
    for name in _public_modules():
        module = importlib.import_module(name)
        out.append((name, module))
        if name == "pneumarm":
            for n in pneumarm.__all__:
                if n.startswith("_"):
                    continue
                obj = getattr(pneumarm, n)
                out.append((f"pneumarm.{n}", obj))
                if inspect.isclass(obj):
                    out += [(f"pneumarm.{n}.{m}", getattr(obj, m)) for m in vars(obj) if not m.startswith("_")]
            continue
        for n, obj in vars(module).items():
            if (not n.startswith("_") and (inspect.isfunction(obj) or inspect.isclass(obj))
                    and obj.__module__ == name):
                out.append((f"{name}.{n}", obj))
    return out


def test_every_public_name_of_pneumarm_is_documented(site):
    names = _public_names()
    assert len(names) > 200
    undocumented = [anchor for anchor, obj in names if not (inspect.getdoc(obj) or "").strip()]
    assert undocumented == []
    ids = _parse(site / "api" / "python" / "index.html").ids
    missing = [anchor for anchor, _ in names if anchor not in ids]
    assert missing == []
