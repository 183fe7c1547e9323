"""The launcher class Hydra's plugin scan finds; all of it is :class:`copacc.engine.launcher.DaskLauncher`."""

from copacc.engine import launcher as _impl

__all__ = ["DaskLauncher"]


class DaskLauncher(_impl.DaskLauncher):
    """:class:`copacc.engine.launcher.DaskLauncher`, under the name Hydra accepts for a launcher plugin."""
