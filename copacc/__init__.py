"""copacc — context-driven personalised ACC (CoP-ACC) as an experiment-tracking model zoo.

The package learns how one driver wants the car to accelerate during a highway overtake from
the moments that driver overrode the ACC with the throttle. Its embedded default data source is
a digital twin of the paper's experiment (:mod:`copacc.data.twin`).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("copacc")
except PackageNotFoundError:  # pragma: no cover - running from a source tree without install
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]

from copacc.resolvers import register_resolvers as _register_resolvers

_register_resolvers()     # ${copacc.sweep_id:}, used by the root config before any app code runs
