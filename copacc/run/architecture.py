"""copacc's layers as the code has them: which package imports which, read from the source.

:func:`import_graph` parses every module of the installed copacc (``ast``, nothing is imported) and
counts the imports from one top-level package (``cli``, ``report``, ``run``, ``search``, ``evaluate``, ``zoo``,
``data``, ``detect``, ``tracking``, and the top-level modules as ``core``) to another. :data:`LAYERS`
is the intended order, from the entry points down: a package may import only packages of its own
layer or below. :func:`upward_imports` lists the imports that break it (a test keeps the list
empty), :func:`layer_table` is the generated table of ``docs/architecture.md`` and
:func:`plot_layers` its figure (``make docs``).

Examples
--------
>>> g = import_graph()
>>> int(g.loc["run", "cli"]), int(g.loc["cli", "run"]) > 0      # the library never imports the CLI
(0, True)
>>> upward_imports()
[]
"""

from __future__ import annotations

import ast
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["LAYERS", "ROLES", "package_of", "import_graph", "upward_imports", "layer_table", "layers_table",
           "plot_layers"]

#: the layers, top (entry points) to bottom (foundations); packages in one layer may import each other
LAYERS: tuple[tuple[str, ...], ...] = (
    ("cli",),                        # thin Hydra / argparse wrappers
    ("report",),                     # the page writers: each docs/ page one module, the shared block writer
    ("run", "search"),               # the tasks: train-and-log, sweeps, leaderboard, results, the Optuna search
    ("evaluate", "export"),          # protocols, metrics, statistics, the leaderboard's tables; ONNX export, the fast runtime
    ("zoo",),                        # the models: every stage and end-to-end baseline
    ("data", "detect", "tracking", "engine"),  # twin, ingestion, EventSet; overtake detection; the MLflow store; the Dask engine
    ("core",),                       # copacc/*.py: paths, locks, plots
)


#: what each package holds (the layer table of docs/architecture.md; ``cli``, ``report``, ``run`` and ``core`` also list
#: their modules, read from the source)
ROLES: dict[str, str] = {
    "cli": "thin wrappers, one command each (`python -m copacc.cli.<name>`)",
    "report": "the page writers, each page of docs/ one module, reading what the tasks recorded; `blocks`: "
              "the block writer they share",
    "run": "the tasks as functions, called by the commands",
    "search": "the Optuna search (space, sampler, pruning, storage, records)",
    "evaluate": "protocols (paper 80/20, repeated CV), splits, metrics, SHAP, statistics, the leaderboard's tables",
    "export": "ONNX export of fitted models, their graphs, and the runtime that serves them",
    "zoo": "every model: clusterers, K selectors, classifiers, decoders, the hybrid, end-to-end baselines; "
           "`tags` and the `registry` built from the config files",
    "data": "the twin, ingestion (readers, channel maps, synchronisation), the EventSet",
    "detect": "overtake detection from the lane channel or the kinematics",
    "tracking": "the MLflow store (runs, artifacts, models, lifecycle, secrets): the only code that imports mlflow",
    "engine": "the Dask engine (local or remote cluster) and the Hydra launcher on it",
    "core": "the top-level modules",
}


def _root() -> Path:
    import copacc
    return Path(copacc.__file__).resolve().parent


def package_of(module: str) -> str | None:
    """``copacc.zoo.clustering`` -> ``zoo``; ``copacc.plots`` -> ``core``; non-copacc -> None."""
    parts = module.split(".")
    if parts[0] != "copacc":
        return None
    if len(parts) == 1:
        return "core"
    sub = parts[1]
    return sub if (_root() / sub).is_dir() and sub != "conf" else "core"


def _imports(path: Path, module: str) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:         # relative: resolve against this module's package
                base = module.split(".")[: -node.level]
                out.append(".".join(base + ([node.module] if node.module else [])))
            elif node.module:
                out.append(node.module)
                if node.module == "copacc":       # from copacc import tracking: the subpackage
                    out += [f"copacc.{a.name}" for a in node.names]
    return out


def _modules() -> list[tuple[str, Path]]:
    root = _root()
    mods = []
    for p in sorted(root.rglob("*.py")):
        rel = p.relative_to(root.parent).with_suffix("")
        if "conf" in rel.parts:
            continue
        name = ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
        mods.append((name, p))
    return mods


def import_graph() -> pd.DataFrame:
    """Import counts between copacc's packages: rows import columns (module-level and inside functions)."""
    names = [p for layer in LAYERS for p in layer]
    g = pd.DataFrame(0, index=names, columns=names)
    for module, path in _modules():
        src = package_of(module)
        for target in _imports(path, module):
            dst = package_of(target)
            if dst is not None and dst != src:
                g.loc[src, dst] += 1
    return g


def _layer(pkg: str) -> int:
    return next(i for i, layer in enumerate(LAYERS) if pkg in layer)


def upward_imports() -> list[str]:
    """``"<module> imports <module>"`` for every import of a package from a layer above its own."""
    bad = []
    for module, path in _modules():
        src = package_of(module)
        for target in _imports(path, module):
            dst = package_of(target)
            if dst is not None and _layer(dst) < _layer(src):
                bad.append(f"{module} imports {target}")
    return sorted(set(bad))


def layer_table() -> str:
    """The Markdown table of :func:`import_graph` (rows import columns; ``·`` for none)."""
    g = import_graph()
    head = "| imports → | " + " | ".join(g.columns) + " |"
    lines = [head, "|" + "---|" * (len(g.columns) + 1)]
    for r in g.index:
        cells = ["·" if v == 0 else str(int(v)) for v in g.loc[r]]
        lines.append(f"| **{r}** (layer {_layer(r) + 1}) | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _module_names(pkg: str) -> list[str]:
    """The public modules of ``pkg`` (``core``: copacc's top-level modules), by name."""
    root = _root() if pkg == "core" else _root() / pkg
    return sorted(p.stem for p in root.glob("*.py") if not p.stem.startswith("_"))


def layers_table() -> str:
    """The Markdown table of :data:`LAYERS` with :data:`ROLES` (the modules of ``cli``, ``run``, ``core``).

    >>> layers_table().splitlines()[2].startswith("| 1 | `cli/` | thin wrappers")
    True
    """
    lines = ["| layer | packages | what lives there |", "|---|---|---|"]
    for i, layer in enumerate(LAYERS):
        pkgs = ", ".join("`copacc/*.py` (core)" if p == "core" else f"`{p}/`" for p in layer)
        roles = []
        for p in layer:
            role = f"{p}: {ROLES[p]}" if len(layer) > 1 else ROLES[p]
            if p in ("cli", "report", "run", "core"):
                role += " — " + ", ".join(f"`{m}`" for m in _module_names(p))
            roles.append(role)
        lines.append(f"| {i + 1} | {pkgs} | " + "; ".join(roles) + " |")
    return "\n".join(lines)


def plot_layers(path: Path, layers: Sequence[Sequence[str]] = LAYERS) -> Path:
    """The layers as rows of boxes, an arrow per importing pair (width by count); PNG and SVG."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from copacc.plots import save_figure
    g = import_graph()
    pos = {}
    for i, layer in enumerate(layers):
        for j, pkg in enumerate(layer):
            pos[pkg] = ((j + 1) / (len(layer) + 1), 1 - i / (len(layers) - 1))
    fig, ax = plt.subplots(figsize=(7.5, 6.5))
    mx = max(int(g.to_numpy().max()), 1)
    for src in g.index:
        for dst in g.columns:
            n = int(g.loc[src, dst])
            if n == 0:
                continue
            (x0, y0), (x1, y1) = pos[src], pos[dst]
            up = _layer(dst) < _layer(src)
            ax.annotate("", xy=(x1, y1 + 0.035 if y1 < y0 else y1 - 0.035), xytext=(x0, y0 - 0.035 if y1 < y0 else y0),
                        arrowprops={"arrowstyle": "-|>", "lw": 0.5 + 3 * np.sqrt(n / mx),
                                    "color": "tab:red" if up else "0.55", "alpha": 0.8,
                                    "connectionstyle": "arc3,rad=0.08"})
    for pkg, (x, y) in pos.items():
        ax.text(x, y, pkg, ha="center", va="center", fontsize=11,
                bbox={"boxstyle": "round,pad=0.4", "fc": "white", "ec": "0.2"})
    for i in range(len(layers)):
        ax.text(-0.02, 1 - i / (len(layers) - 1), f"layer {i + 1}", ha="right", va="center", fontsize=8, color="0.4")
    ax.set_xlim(-0.15, 1.0)
    ax.set_ylim(-0.1, 1.1)
    ax.axis("off")
    ax.set_title("copacc's packages: arrows point from importer to imported (width ~ number of imports)",
                 fontsize=9)
    return save_figure(fig, Path(path))
