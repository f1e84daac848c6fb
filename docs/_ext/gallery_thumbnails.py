"""Sphinx extension: a gallery of the executed notebooks, each shown by one of its own figures.

The directive ``gallery-thumbnails`` (on the gallery's index page) lists the notebooks of its
folder, each as its title and a thumbnail linking to it.  The thumbnail is a figure the notebook
drew when the site was built (conf.py ``gallery_thumbnails`` says which: ``{name: k}``, the k-th
image, 0 by default), so it is always the current code's figure; built without executing the
notebooks, the gallery lists their titles only.
"""

from __future__ import annotations

from docutils import nodes
from docutils.parsers.rst import Directive


class gallery_placeholder(nodes.General, nodes.Element):
    """Replaced by the thumbnails once every notebook has been read."""


class GalleryThumbnails(Directive):
    """``.. gallery-thumbnails::``: the notebooks next to this page, as thumbnails."""

    has_content = False

    def run(self) -> list[nodes.Node]:
        env = self.state.document.settings.env
        env.gallery_thumbnail_pages = getattr(env, "gallery_thumbnail_pages", set()) | {env.docname}
        return [gallery_placeholder()]


def _notebooks(env, page: str) -> list[str]:
    """Docnames of the notebooks in ``page``'s folder, sorted."""
    folder = page.rpartition("/")[0]
    return sorted(doc for doc in env.found_docs
                  if doc.rpartition("/")[0] == folder and str(env.doc2path(doc)).endswith(".ipynb"))


def _thumbnail(env, docname: str, which: int) -> nodes.image | None:
    images = list(env.get_doctree(docname).findall(nodes.image))
    if not images:
        return None
    image = images[min(which, len(images) - 1)].deepcopy()
    for key in ("width", "height", "scale", "align"):
        image.attributes.pop(key, None)
    image["alt"] = env.titles[docname].astext() if docname in env.titles else docname
    image["classes"] = ["gallery-thumbnail"]
    return image


def _resolve(app, doctree, fromdocname) -> None:
    env = app.builder.env
    choice = app.config.gallery_thumbnails
    for placeholder in list(doctree.findall(gallery_placeholder)):
        grid = nodes.container(classes=["gallery-grid"])
        for doc in _notebooks(env, fromdocname):
            card = nodes.container(classes=["gallery-card"])
            uri = app.builder.get_relative_uri(fromdocname, doc)
            image = _thumbnail(env, doc, int(choice.get(doc.rpartition("/")[2], 0)))
            if image is not None:
                link = nodes.reference(refuri=uri, internal=True)
                link += image
                card += nodes.paragraph("", "", link)
            title = env.titles[doc].astext() if doc in env.titles else doc
            para = nodes.paragraph()
            para += nodes.reference(title, title, refuri=uri, internal=True)
            card += para
            grid += card
        placeholder.replace_self(grid)


def _outdated(app, env, added, changed, removed) -> list[str]:
    """Rewrite the gallery page when a notebook changed (its figures may have)."""
    pages = getattr(env, "gallery_thumbnail_pages", set())
    touched = {d for d in added | changed | removed}
    return sorted(p for p in pages if any(d.rpartition("/")[0] == p.rpartition("/")[0] for d in touched))


def _purge(app, env, docname) -> None:
    getattr(env, "gallery_thumbnail_pages", set()).discard(docname)


def _merge(app, env, docnames, other) -> None:
    env.gallery_thumbnail_pages = (getattr(env, "gallery_thumbnail_pages", set())
                                   | getattr(other, "gallery_thumbnail_pages", set()))


CSS = """
.gallery-grid { display: grid; grid-template-columns: repeat(auto-fill, minmax(14rem, 1fr)); gap: 1rem; }
.gallery-card { border: 1px solid var(--color-background-border, #ddd); border-radius: 0.3rem; padding: 0.5rem; }
.gallery-card img.gallery-thumbnail { width: 100%; height: 10rem; object-fit: contain; }
"""


def _css(app) -> None:
    app.add_css_file("gallery_thumbnails.css")


def _write_css(app, exception) -> None:
    if exception is None and app.builder.format == "html":
        static = app.outdir / "_static"
        static.mkdir(parents=True, exist_ok=True)
        (static / "gallery_thumbnails.css").write_text(CSS)


def setup(app) -> dict:
    app.add_config_value("gallery_thumbnails", {}, "html")
    app.add_node(gallery_placeholder)
    app.add_directive("gallery-thumbnails", GalleryThumbnails)
    app.connect("doctree-resolved", _resolve)
    app.connect("env-get-outdated", _outdated)
    app.connect("env-purge-doc", _purge)
    app.connect("env-merge-info", _merge)
    app.connect("builder-inited", _css)
    app.connect("build-finished", _write_css)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
