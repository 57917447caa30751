"""Fitting that users can judge: phases for demonstrations of different speeds, held-out
scores, and the number of basis functions chosen by cross-validation.

- :mod:`~torch_rwpo.fitting.phases`: ``phases_from_times``, ``phases_from_arc_length``,
  ``aligned_phases`` (dynamic time warping), for ``ProMP.fit(demos, phases=...)``;
- :mod:`~torch_rwpo.fitting.held_out`: ``leave_one_out`` (held-out log-likelihood and
  reconstruction error per demonstration), ``log_likelihood`` at given phases;
- :mod:`~torch_rwpo.fitting.selection`: ``choose_n_basis``.
"""

from torch_rwpo.fitting.held_out import HeldOut, leave_one_out, log_likelihood
from torch_rwpo.fitting.phases import aligned_phases, phases_from_arc_length, phases_from_times
from torch_rwpo.fitting.selection import Selection, choose_n_basis

__all__ = ["HeldOut", "Selection", "aligned_phases", "choose_n_basis", "leave_one_out",
           "log_likelihood", "phases_from_arc_length", "phases_from_times"]
