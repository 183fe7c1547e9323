"""copacc's Dask launcher as a Hydra plugin: ``hydra/launcher=dask`` (``conf/hydra/launcher/dask.yaml``).

Hydra instantiates launchers only from its ``hydra_plugins`` namespace package (it scans it for plugin
classes); the implementation is :mod:`copacc.engine.launcher`. ``hydra_plugins`` itself has no
``__init__.py``: it is a namespace package shared with the other installed plugins.
"""
