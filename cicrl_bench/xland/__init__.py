"""XLand-NS: XLand-MiniGrid-style rule-based grid worlds whose ruleset changes within a lifetime.

Modules: ``constants`` (the integer encoding), ``layouts`` (room grids), ``engine`` (batched numpy
worlds), ``render`` (images and text), ``world`` (the lifetime :class:`~cicrl_bench.domain.Domain`),
``vector`` (natively batched lifetimes), ``ruleset`` / ``generator`` / ``splits`` (tasks), ``env``.
"""
