"""The console scripts: ``usv-train``, ``usv-evaluate``, ``usv-plan``, ``usv-table4``.

Each is a Hydra app over ``conf/`` (``--help``, ``--cfg job``, ``-m`` sweeps) and a short file
over library functions; none imports another.
"""
