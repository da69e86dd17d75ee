"""Progress lines (rate, ETA, no carriage returns off a terminal), tqdm on a terminal, and the relay
that carries counts from threads and processes."""

import io
import multiprocessing
import threading

import pytest

from cicrl_bench.progress import Progress, Relay, Reporter, format_duration, track


class FakeClock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_plain_lines_show_count_rate_and_eta_at_most_every_interval():
    stream, clock = io.StringIO(), FakeClock()
    bar = Progress(100, "job", "episodes", stream=stream, interval=10.0, clock=clock)
    clock.now += 5
    bar.update(25)  # within the interval: no line yet
    assert stream.getvalue() == ""
    clock.now += 5
    bar.update(25)
    bar.note("3/8 lifetimes")
    clock.now += 1
    bar.update(10)
    bar.close()
    bar.close()  # once only
    lines = stream.getvalue().splitlines()
    assert lines == [
        "job: 50/100 episodes (50%) · 5.0 episodes/s · 0:10 elapsed · ETA 0:10",
        "job: 60/100 episodes (60%) · 3/8 lifetimes · 5.5 episodes/s · 0:11 elapsed · ETA 0:07",
    ]
    assert "\r" not in stream.getvalue()


def test_unknown_totals_and_disabled_progress():
    stream, clock = io.StringIO(), FakeClock()
    with Progress(None, "steps", stream=stream, interval=0, clock=clock) as bar:
        clock.now += 2
        bar.update(4)
    assert stream.getvalue().splitlines() == ["steps: 4 it · 2.0 it/s · 0:02 elapsed"] * 2
    silent = io.StringIO()
    with Progress(10, "x", stream=silent, enabled=False) as bar:
        bar.update(3)
        bar.note("n")
    assert silent.getvalue() == ""


def test_arguments_are_checked():
    with pytest.raises(ValueError, match="total must be an int >= 0"):
        Progress(-1, "x")
    with pytest.raises(TypeError, match="desc must be a string"):
        Progress(1, 3)
    with pytest.raises(ValueError, match="interval"):
        Progress(1, "x", interval=-1.0)


def test_a_terminal_gets_a_tqdm_bar():
    pytest.importorskip("tqdm")
    stream = Terminal()
    with Progress(4, "job", "episodes", stream=stream) as bar:
        bar.update(4)
        bar.note("done")
    text = stream.getvalue()
    assert "\r" in text and "4/4" in text and "100%" in text


def test_track_counts_every_item():
    stream = io.StringIO()
    assert list(track(range(3), "items", stream=stream, interval=0)) == [0, 1, 2]
    assert stream.getvalue().splitlines()[-1].startswith("items: 3/3 it (100%)")


def test_durations():
    assert [format_duration(s) for s in (0, 59.4, 61, 3600 * 2 + 61)] == ["0:00", "0:59", "1:01", "2:01:01"]
    assert format_duration(float("inf")) == "?"


def _send_from_a_process(reporter, n):
    for _ in range(n):
        reporter(1, 0)
    reporter(0, 1)
    reporter.close()


@pytest.mark.slow
def test_the_relay_collects_counts_from_threads_and_spawned_processes(monkeypatch):
    monkeypatch.setattr(Reporter, "every", 0.0)
    with Relay() as relay:
        threads = [threading.Thread(target=_send_from_a_process, args=(relay.reporter(i), 5)) for i in range(2)]
        process = multiprocessing.get_context("spawn").Process(target=_send_from_a_process, args=(relay.reporter(9), 7))
        process.start()
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        process.join(timeout=60)
        assert process.exitcode == 0
        messages = []
        for _ in range(200):
            messages += relay.drain()
            if sum(m[1] for m in messages) == 17 and sum(m[2] for m in messages) == 3:
                break
            threading.Event().wait(0.05)
    totals = {tag: sum(m[1] for m in messages if m[0] == tag) for tag in (0, 1, 9)}
    assert totals == {0: 5, 1: 5, 9: 7}


def test_reporter_batches_calls_and_goes_quiet_when_the_relay_is_gone():
    with Relay() as relay:
        reporter = relay.reporter("a")
        for _ in range(10):
            reporter(2, 1)  # the first call is sent, the rest within `every` seconds are summed
        reporter.close()
        messages = []
        for _ in range(100):
            messages += relay.drain()
            if sum(m[1] for m in messages) == 20:
                break
            threading.Event().wait(0.05)
        assert messages[0] == ("a", 2, 1) and sum(m[1] for m in messages) == 20 and len(messages) == 2
        address, key = relay.reporter("b").address, relay.reporter("b").key
    orphan = Reporter(address, key, "b")
    orphan(1, 1)  # the relay is closed: no exception, and nothing more is tried
    orphan(1, 1)
    orphan.close()
