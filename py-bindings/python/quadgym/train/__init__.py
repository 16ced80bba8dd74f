"""Training backends and the comparison of trained agents with the experts.

- :mod:`quadgym.train.compare`: the ``quadgym-compare`` command (SB3 by default; ``--backend fast`` or
  ``--backend rllib``), its tables and plots;
- :mod:`quadgym.train.fast`: PPO on skrl over one large native batch (``pip install 'quadgym[fast]'``);
- :mod:`quadgym.train.rllib`: Ray RLlib and Tune on native batches (``pip install 'quadgym[rllib]'``).

Importing this package imports none of them, and none of them is imported by ``import quadgym``: each imports
its backend (torch, stable-baselines3, skrl, ray) only when it trains.
"""

from __future__ import annotations
