"""The thesis experiment (``grfsim paper``), built above the library: it takes the stages,
the pipeline and the results only through their public names, and nothing in the library
imports it (the commands do: ``grfsim paper``, ``grfsim warmup``).

``paper.paper`` runs it, ``paper.scenes`` gives its scene documents; ``paper_body``, ``paper_report``,
``paper_periodic`` and ``paper_together`` are its parts (one body, the report, the periodic
cells, the bodies run together)."""
