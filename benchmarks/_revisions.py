"""Shared by the side-by-side benchmarks: a revision of copacc checked out with its own editable install.

:func:`checkout` puts ``rev`` into a temporary git worktree and makes a small virtual environment that
sees the project venv's installed packages (a ``.pth`` line; no pip or setuptools of its own) with that
worktree's copacc installed editable on top: both revisions run the same locked dependencies, only the
code differs.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import sysconfig
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def git(*args: str) -> str:
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()


def make_venv(where: Path, tree: Path) -> Path:
    """A venv at ``where`` seeing the project venv's packages, with ``tree``'s copacc installed editable."""
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(where)], check=True)
    py = where / "bin" / "python"
    site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    (Path(site) / "_copacc_project_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run([str(py), "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation", "-e", str(tree)],
                   check=True, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    return py


@contextlib.contextmanager
def checkout(rev: str, scratch: Path) -> Iterator[tuple[Path, Path]]:
    """``(worktree, python)`` of revision ``rev`` under ``scratch``; the worktree is removed after."""
    tree = scratch / f"tree-{rev}"
    git("worktree", "add", "--force", "--detach", str(tree), rev)
    try:
        yield tree, make_venv(scratch / f"venv-{rev}", tree)
    finally:
        git("worktree", "remove", "--force", str(tree))


def clean_env(**extra: str) -> dict[str, str]:
    """This process's environment without copacc's and MLflow's variables, plus ``extra``."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("COPACC_", "MLFLOW_"))}
    return {**env, **extra}
