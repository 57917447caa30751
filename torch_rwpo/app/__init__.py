"""The application: run configurations and the ``torch-rwpo`` command line.

- :mod:`~torch_rwpo.app.config`: TOML run configurations, validated;
- :mod:`~torch_rwpo.app.runner`: running a configuration (demonstrations -> ProMP -> RWPO);
- :mod:`~torch_rwpo.app.cli`: the ``torch-rwpo`` command (``python -m torch_rwpo``);
- :mod:`~torch_rwpo.app.many`: many tasks in one call (task sets, executors, shards).
"""
