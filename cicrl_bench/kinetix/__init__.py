"""Kinetix-NS: 2-D rigid-body physics tasks (make green touch blue, avoid red) on pymunk.

Modules: :mod:`~cicrl_bench.kinetix.level` (scene model and JSON format),
:mod:`~cicrl_bench.kinetix.physics` (physics parameters, Table 4 sampling, drift),
:mod:`~cicrl_bench.kinetix.simulator` (one inner episode), :mod:`~cicrl_bench.kinetix.render`
(pixel and symbolic observations), :mod:`~cicrl_bench.kinetix.generator` (procedural
training levels) and :mod:`~cicrl_bench.kinetix.world` (the domain the lifetime drives).
"""

# Registers the scripted controllers that some shipped levels name as their solution.
from cicrl_bench.kinetix import controllers as _controllers  # noqa: F401
