"""copacc's page writers: each page of ``docs/`` (and its README block) one module.

They read what the tasks of :mod:`copacc.run` recorded — the MLflow store, the stored records of the
generated blocks — and write Markdown, figures and tables; they compute no result of their own beyond
the statistics of the page. :mod:`copacc.report.blocks` is the block writer they share: marked blocks
in a page (``<!-- gen:NAME -->``, ``<!-- NAME:headline -->``), replaced in place.

========================  ==============================================  ===================
module                    page                                            command
========================  ==============================================  ===================
``results``               docs/results.md, the README's results table     ``make results``
``calibration``           docs/calibration.md                             ``make calibration``
``crossover``             docs/crossover.md                               ``make crossover``
``fleet``                 docs/fleet.md                                   ``make fleet``
``personalise``           docs/personalisation.md                         ``make personalise``
``docs``                  the generated blocks of README.md and docs/     ``make docs``
========================  ==============================================  ===================
"""
