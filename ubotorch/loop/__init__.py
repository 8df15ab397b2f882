"""The BO loop: the protocol every loop implements, ``BayesianOptimizer``, its options and records.

``protocol`` (``Loop``: ask, tell, run, resume), ``bayesian_optimizer``, ``config`` (options and
the paper's presets), ``optim`` (the acquisition's maximisation), ``result``, ``records`` (the
JSON-lines log, atomic writes), ``covariance_log`` and ``seeding`` (seeds by run, evaluation and
stream). Names are exported lazily (PEP 562); the first use of a name imports its module.
"""

from ubotorch.lazy_exports import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(__name__, {
    "bayesian_optimizer": ("BayesianOptimizer",),
    "protocol": ("Loop",),
    "config": ("LoopConfig", "PRESETS"),
    "result": ("Result",),
    "optim": ("optimize_acquisition",),
}, globals())
