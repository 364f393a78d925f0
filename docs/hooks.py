"""MkDocs hooks: the API reference, one page per public module of ``src/invpend``, made at build time so that every
module is in it by construction (a new module gets its page and its place in the navigation without an edit here).
"""

from __future__ import annotations

from pathlib import Path

from mkdocs.structure.files import File

SOURCE = Path(__file__).resolve().parents[1] / "src" / "invpend"
REFERENCE = "API reference"
LAYERS = {"": "The package", "rig": "The rig", "envs": "The task and its environments", "controllers": "Controllers",
          "agents": "Agents", "evaluation": "Evaluation", "training": "Training", "identify": "Identification",
          "runs": "Runs", "reproduction": "The reproduction", "export": "Export", "host": "The host"}
"""The folders in the order the data flows (``docs/architecture.md``), each a section of the reference."""


def public_modules() -> dict[str, list[str]]:
    """The public modules by folder: every ``.py`` whose name and folder do not start with ``_``."""
    found: dict[str, list[str]] = {folder: [] for folder in LAYERS}
    for path in sorted(SOURCE.rglob("*.py")):
        parts = path.relative_to(SOURCE).with_suffix("").parts
        if any(p.startswith("_") and p != "__init__" for p in parts) or "__pycache__" in parts:
            continue
        parts = parts[:-1] if parts[-1] == "__init__" else parts
        folder = parts[0] if len(parts) > 1 or (parts and (SOURCE / parts[0]).is_dir()) else ""
        found.setdefault(folder, []).append(".".join(("invpend", *parts)))
    return {folder: sorted(names, key=lambda n: (n.count("."), n)) for folder, names in found.items() if names}


def _page(name: str) -> str:
    return f"reference/{name}.md"


def on_config(config, **kwargs):
    sections = [{LAYERS.get(folder, folder): [{name: _page(name)} for name in names]}
                for folder, names in public_modules().items()]
    for i, entry in enumerate(config.nav):
        if isinstance(entry, dict) and REFERENCE in entry:
            config.nav[i] = {REFERENCE: ["api.md", *sections]}
    return config


def on_files(files, config, **kwargs):
    for names in public_modules().values():
        for name in names:
            files.append(File.generated(config, _page(name), content=f"# `{name}`\n\n::: {name}\n"
                                        "    options:\n      show_root_heading: false\n"))
    return files
