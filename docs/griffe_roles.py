"""A griffe extension for the API reference: the docstrings' Sphinx roles (``:class:`~invpend.errors.PolicyError```,
``:func:`simulate```) become mkdocstrings cross-references that link, where the target is documented, and code
otherwise; a reST literal block (a paragraph ending in ``::`` and the indented lines after it) becomes a code block,
its ``::`` a colon. The docstrings keep their reST, which ``help()`` and editors show as it is.

A name is looked up as written, then from the object's class, its module and the package, as Sphinx does.
"""

from __future__ import annotations

import re

import griffe

ROLE = re.compile(r":(?:py:)?(class|func|meth|mod|data|attr|exc|obj|const):`(~?)([^`<>]+?)`")


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def literal_blocks(text: str) -> str:
    """``text`` with each reST literal block as a fenced code block: ``Example::`` then an indented block becomes
    ``Example:`` and the block in a fence (a lone ``::`` goes); the roles inside it are left as they are."""
    lines, out, i = text.split("\n"), [], 0
    while i < len(lines):
        line = lines[i]
        if not line.rstrip().endswith("::"):
            out.append(line)
            i += 1
            continue
        head = line.rstrip()[:-2].rstrip()
        base = _indent(line)
        block, j = [], i + 1
        while j < len(lines) and (not lines[j].strip() or _indent(lines[j]) > base):
            block.append(lines[j])
            j += 1
        while block and not block[-1].strip():
            block.pop()
        while block and not block[0].strip():
            block.pop(0)
        if not any(b.strip() for b in block):  # no block follows: a colon is all it says
            out.append(head + ":" if head.strip() else line)
            i += 1
            continue
        cut = min(_indent(b) for b in block if b.strip())
        if head.strip():
            out.append(head + (":" if not head.endswith(":") else ""))
        out += ["", " " * base + "```python", *[" " * base + b[cut:] for b in block], " " * base + "```", ""]
        i = j
    return "\n".join(out)


def _documented(pkg, path: str):
    if not path.startswith(pkg.path + ".") and path != pkg.path:
        return None
    try:
        obj = pkg[path[len(pkg.path) + 1:]] if path != pkg.path else pkg
    except (KeyError, ValueError, griffe.AliasResolutionError, griffe.CyclicAliasError):
        return None
    try:
        if obj.is_alias:
            obj = obj.final_target
    except (griffe.AliasResolutionError, griffe.CyclicAliasError):
        return None
    if any(part.startswith("_") and not part.startswith("__") for part in obj.path.split(".")):
        return None  # private: not in the reference
    return obj.path


def _resolve(pkg, obj, target: str) -> str | None:
    scopes = []
    scope = obj
    while scope is not None:
        scopes.append(scope.path)
        scope = scope.parent
    for candidate in [target, *(f"{s}.{target}" for s in scopes)]:
        found = _documented(pkg, candidate)
        if found:
            return found
    return None


class SphinxRoles(griffe.Extension):
    def on_package(self, *, pkg, **kwargs) -> None:
        self._walk(pkg, pkg)

    def _walk(self, pkg, obj) -> None:
        if obj.is_alias:
            return
        if obj.docstring is not None:
            text = literal_blocks(obj.docstring.value)
            obj.docstring.value = ROLE.sub(lambda m: self._link(pkg, obj, m), text)
        for member in obj.members.values():
            if not member.is_alias:
                self._walk(pkg, member)

    def _link(self, pkg, obj, match) -> str:
        _, short, target = match.groups()
        target = target.strip().rstrip("()")
        shown = target.rsplit(".", 1)[-1] if short else target
        path = _resolve(pkg, obj, target)
        return f"[`{shown}`][{path}]" if path else f"`{shown}`"
