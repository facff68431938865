"""Gradient estimators and the metalearner: eR (eq. 5), G(PO)MDP (eq. 21), Autodetect (§V-E)."""

from ferry_gcs.learning.learners import autodetect, metalearner, reinforce

__all__ = ["autodetect", "metalearner", "reinforce"]
