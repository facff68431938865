"""The model-free learners (numpy + stdlib only): reward, policies, PGRL, metalearner, Autodetect.

The learner sees nothing of the world but `TourReport`s; one `Agent` per algorithm serves both the
lab (``ferry_gcs.experiments``) and the daemon.
"""

from ferry_gcs.learning.agent import Agent, make_agent
from ferry_gcs.learning.check import PolicyCheck, check_policy
from ferry_gcs.learning.config import LearnerConfig
from ferry_gcs.learning.records import Algorithm, ProblemInfo, RunUpdate, TrialUpdate
from ferry_gcs.learning.reward import reward, tour_reward
from ferry_gcs.learning.trial import NodeReport, PowerParams, Proposal, TourReport

__all__ = [
    "Agent",
    "Algorithm",
    "LearnerConfig",
    "NodeReport",
    "PolicyCheck",
    "PowerParams",
    "ProblemInfo",
    "Proposal",
    "RunUpdate",
    "TourReport",
    "TrialUpdate",
    "check_policy",
    "make_agent",
    "reward",
    "tour_reward",
]
