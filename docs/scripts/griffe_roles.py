"""Griffe extensions for the API reference: template systems' docstrings, and Sphinx roles as cross-references.

:class:`TemplateSystems` gives each Drake template system (``Name = Name_[None]``) the
docstring it has at run time. :class:`SphinxRoles`:

The package's docstrings name other objects the Sphinx way, ``:func:`simulate```,
``:class:`~cybhand_drake.diagram.ClosedLoop```, ``:data:`FAULT_KINDS```. Markdown has no
such roles, so this rewrites each one, once the package is loaded, into an autorefs
link to the object's section of the API reference, ``[`simulate`][cybhand_drake.simulation.simulate]``
(``~`` shows the last name only, as in Sphinx). A name is looked up as Sphinx would:
as written, then relative to the object whose docstring names it and each scope
around it. A target that the reference does not render (a private name, an object of
another package, an attribute described only in its class's ``Attributes:`` section)
stays a code span, so no link is left dangling.
"""

from __future__ import annotations

import re

import griffe

ROLE = re.compile(r":(?:py:)?(?P<role>func|class|mod|data|meth|attr|exc|obj|const):`(?P<target>[^`]+)`")


def _rendered(obj) -> bool:
    """Whether the API reference renders ``obj`` (the mkdocstrings options in mkdocs.yml)."""
    if obj.is_alias:
        try:
            obj = obj.final_target
        except (griffe.AliasResolutionError, griffe.CyclicAliasError):
            return False
    parts = obj.path.split(".")
    if parts[0] != "cybhand_drake" or any(p.startswith("_") for p in parts[1:]):
        return False
    current = obj
    while current is not None and not current.is_module:
        if not current.has_docstring:  # show_if_no_docstring: false
            return False
        current = current.parent
    return True


def _lookup(collection, path: str):
    try:
        return collection[path]
    except (KeyError, ValueError, griffe.AliasResolutionError, griffe.CyclicAliasError):
        return None


def _resolve(obj, target: str, collection):
    """The object ``target`` names in the docstring of ``obj``, or None."""
    name = target.lstrip(".")
    scopes = []
    scope = obj
    while scope is not None:
        scopes.append(scope.path)
        scope = scope.parent
    for candidate in [name, *(f"{s}.{name}" for s in scopes)]:
        found = _lookup(collection, candidate)
        if found is not None:
            return found
    return None


class SphinxRoles(griffe.Extension):
    """Rewrite Sphinx roles in every docstring of a loaded package."""

    def on_package(self, *, pkg, loader, **kwargs) -> None:
        collection = loader.modules_collection
        for obj in _walk(pkg):
            if obj.docstring is not None and ":`" in obj.docstring.value:
                obj.docstring.value = ROLE.sub(lambda m: _link(obj, m, collection), obj.docstring.value)


def _walk(obj, seen=None):
    seen = set() if seen is None else seen
    if obj.path in seen:
        return
    seen.add(obj.path)
    yield obj
    for member in obj.members.values():
        if not member.is_alias:
            yield from _walk(member, seen)


def _link(obj, match: re.Match, collection) -> str:
    target = match["target"].strip()
    shown = target.lstrip("~").lstrip(".")
    if target.startswith("~"):
        shown = shown.split(".")[-1]
    if match["role"] in ("func", "meth"):
        shown += "()" if not shown.endswith(")") else ""
    found = _resolve(obj, target.lstrip("~"), collection)
    if found is None or not _rendered(found):
        return f"`{shown}`"
    path = found.final_target.path if found.is_alias else found.path
    return f"[`{shown}`][{path}]"


TEMPLATE = re.compile(r"^(?P<name>\w+)_\[None\]$")


class TemplateSystems(griffe.Extension):
    """The docstrings of the package's Drake template systems, which only Python can read.

    A system defined with ``TemplateSystem.define`` is a function ``Name_(T)`` whose
    inner class carries the docstring, and ``Name = Name_[None]`` is its float system,
    the name users take. A static reading sees neither docstring; this gives ``Name``
    the docstring of the class it is at run time, so the reference renders it, and
    ``Name_`` one line that says what it is.
    """

    def on_package(self, *, pkg, loader, **kwargs) -> None:
        import importlib
        import inspect

        for obj in _walk(pkg):
            if not obj.is_module:
                continue
            for member in list(obj.members.values()):
                if member.is_alias or member.docstring is not None:
                    continue
                if member.is_function and any("TemplateSystem.define" in str(d.value) for d in member.decorators):
                    name = member.name.removesuffix("_")
                    text = (f"The scalar-type template of [`{name}`][{obj.path}.{name}]: `{member.name}[T]` for T in float "
                            f"and AutoDiffXd (`{name}` is `{member.name}[None]`, the float one).")
                    member.docstring = griffe.Docstring(text, parent=member, lineno=member.lineno)
                    continue
                if not member.is_attribute:
                    continue
                if not TEMPLATE.match(str(member.value or "")):
                    continue
                system = getattr(importlib.import_module(obj.path), member.name, None)
                text = inspect.getdoc(system) if system is not None else None
                if text:
                    member.docstring = griffe.Docstring(text, parent=member, lineno=member.lineno)
