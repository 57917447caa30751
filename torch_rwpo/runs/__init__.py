"""What makes a run durable: checkpoints, history, fingerprints, interrupts, safe files,
result files.

- :mod:`~torch_rwpo.runs.checkpoint`: the state of a run, written while it runs, resumed.
- :mod:`~torch_rwpo.runs.history`: the per-iteration statistics, appended in blocks.
- :mod:`~torch_rwpo.runs.fingerprint`: what determines a run, compared on resume.
- :mod:`~torch_rwpo.runs.interrupt`: stopping after the iteration on a signal.
- :mod:`~torch_rwpo.runs.files`: checked, atomic writes and reads of every file.
- :mod:`~torch_rwpo.runs.results`: result files (:func:`save_result`, :func:`load_result`).
"""
