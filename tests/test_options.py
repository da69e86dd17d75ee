"""Keyword options defined once: split among the parts that define them, shown in the signature."""

from __future__ import annotations

import inspect

import pytest

from cicrl_bench.options import OptionGroups


def lifetime(domain, *, episodes: int = 25, notify: str = "hidden"):
    return episodes, notify


def world(*, size: int = 9, pool=None):
    return size, pool


OPTIONS = OptionGroups("ToyEnv", lifetime, world)


def test_options_go_to_their_part_with_the_parts_defaults():
    assert OPTIONS.split({"size": 5, "episodes": 3}) == [{"episodes": 3, "notify": "hidden"}, {"size": 5, "pool": None}]
    assert OPTIONS.names == ("episodes", "notify", "size", "pool")


def test_unknown_options_are_refused_by_name():
    with pytest.raises(
        TypeError, match=r"ToyEnv got unexpected keyword argument\(s\) 'colour'; its options are: episodes"
    ):
        OPTIONS.split({"colour": 1})


def test_the_forwarding_init_shows_every_option():
    class ToyEnv:
        @OPTIONS.signature
        def __init__(self, n: int = 1, **options):
            self.parts = OPTIONS.split(options)

    params = inspect.signature(ToyEnv).parameters
    assert list(params) == ["n", "episodes", "notify", "size", "pool"]
    assert params["size"].default == 9 and params["size"].kind is inspect.Parameter.KEYWORD_ONLY


def test_two_parts_cannot_define_one_option():
    with pytest.raises(ValueError, match="share names"):
        OptionGroups("Twice", world, world)
