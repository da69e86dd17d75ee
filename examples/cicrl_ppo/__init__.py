"""Reference sequence-policy agents for cicrl-bench: models, a PPO loop with truncated BPTT, an evaluation adapter.

An example package, not a dependency of ``cicrl_bench``: it uses only the package's public API
(``gymnasium.make`` / ``make_vec`` on the ``CICRL/`` IDs, :func:`cicrl_bench.evaluate`,
:mod:`cicrl_bench.metrics`). The scripts one folder up (``sequence_policy_adapter.py``,
``static_vs_ns_experiment.py``, the RecurrentPPO examples) import it from there.

* :mod:`.models` — the policy interface, the CICRL paper's TstepEncoder (XLand and Kinetix), the
  GRU, gated delta-rule and causal transformer backbones, actor and critic heads;
* :mod:`.ppo` — the hyper-parameters (one dataclass) and the PPO training loop;
* :mod:`.agent` — a trained policy as an agent of :func:`cicrl_bench.evaluate`;
* :mod:`.progress` — one plain progress line per interval, with rate and ETA.
"""
