"""copacc's typed root configs, stored in Hydra's ConfigStore whenever Hydra starts.

Hydra imports every module of its ``hydra_plugins`` namespace package when it initialises (as for the
joblib launcher's own structured config), before it composes a config: the ``schema_<command>`` entries
that each ``conf/<command>.yaml`` starts with (:mod:`copacc.app_configs`) are there for the apps, for
``hydra.compose`` in a test or a notebook, and for the search's trials alike. Registering them here
rather than on ``import copacc`` keeps the schemas out of the twin's and the builder's worker
processes, whose cache keys digest every copacc module they load (:mod:`copacc.data.provenance`).
"""

from copacc.app_configs import register_schemas

register_schemas()
