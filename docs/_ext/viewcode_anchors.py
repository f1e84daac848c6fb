"""Sphinx extension: the source view's ``[docs]`` links find the object they point to.

``sphinx.ext.viewcode`` keeps one module name per source module for its back links: the
first one the module's objects were documented under.  ``flexmanip.paper`` is first met
through the re-exported ``flexmanip.paper_cases`` (``flexmanip``), so the link of every
other object of that source, documented as ``flexmanip.paper.PaperCase``, pointed to
``#flexmanip.PaperCase``, which does not exist.  This adds that anchor to the object's
signature, so each back link lands on the object whichever name documented it first.
"""

from __future__ import annotations

from sphinx import addnodes
from sphinx.ext.viewcode import _get_full_modname


def _add_anchors(app, doctree) -> None:
    modules = getattr(app.env, "_viewcode_modules", {})
    taken = {i for node in doctree.findall(addnodes.desc_signature) for i in node["ids"]}
    for sig in doctree.findall(addnodes.desc_signature):
        module, fullname = sig.get("module"), sig.get("fullname")
        if not module or not fullname:
            continue
        entry = modules.get(_get_full_modname(module, fullname) or "")
        if not entry:                       # not in the source view (or its source was not found)
            continue
        refname = entry[3]
        anchor = f"{refname}.{fullname}"
        if refname != module and anchor not in taken:
            sig["ids"].append(anchor)
            taken.add(anchor)


def setup(app) -> dict:
    app.setup_extension("sphinx.ext.viewcode")
    app.connect("doctree-read", _add_anchors, priority=600)    # after viewcode's own (500)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
