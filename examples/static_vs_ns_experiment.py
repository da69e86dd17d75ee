"""Static vs non-stationary vs domain-randomised training on XLand-NS (the CICRL paper's section 5.2) at CPU scale.

Trains the same sequence policy (``cicrl_ppo``: TstepEncoder, a GRU / gated delta-rule / causal
transformer backbone, PPO with truncated BPTT) with the same budget, seeds and hyper-parameters on
``CICRL/XLand-Static-v0``, ``CICRL/XLand-NS-v0`` and ``CICRL/XLand-DR-v0``, scores every frozen
policy and a random agent on the held-out test rulesets under the static and the NS schedule, and
writes ``<out>/RESULTS.md``: the paper's Table 1 layout with 95% bootstrap CIs, paired
differences, learning curves and adaptation curves (PNG), and, with several budgets, how the gap
between regimes moves with budget. Every ``cicrl_ppo.ppo.Args`` field is a flag too (``--help``).

Runs go to ``--runs`` (train logs, checkpoints, result JSONs) and are reused by a rerun with the
same settings. Needs the ``examples`` and ``plot`` extras.

    python examples/static_vs_ns_experiment.py --budgets 1000000,3000000 --out docs
"""

from cicrl_ppo.experiment import main

if __name__ == "__main__":
    main(description=__doc__.splitlines()[0])
