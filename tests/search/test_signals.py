"""Stop signals: recorded by the handler, raised where the search checks, at once only where allowed."""

import os
import signal
import time

import pytest

from evoskill.search.signals import Stopped, StopSignals


def test_a_signal_is_raised_at_the_next_check_not_where_it_lands():
    with StopSignals() as signals:
        signals.check()  # nothing asked yet
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.01)  # the handler has run: it did not raise here
        with pytest.raises(Stopped) as stop:
            signals.check()
    assert stop.value.signum == signal.SIGTERM and str(stop.value) == "SIGTERM"


def test_an_interruptible_block_is_cut_short_at_once():
    with StopSignals() as signals:
        with pytest.raises(Stopped) as stop:
            with signals.interruptible():
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(30)  # a long evaluation in this process
        assert stop.value.signum == signal.SIGINT
        with pytest.raises(Stopped):  # and the request stands: the search stops at its next check
            signals.check()


def test_an_interruptible_block_does_not_start_once_a_stop_was_asked():
    started = False
    with StopSignals() as signals:
        os.kill(os.getpid(), signal.SIGTERM)
        with pytest.raises(Stopped):
            with signals.interruptible():
                started = True
    assert not started


def test_the_previous_handlers_come_back_and_an_inactive_instance_never_stops():
    before = signal.getsignal(signal.SIGTERM)
    with StopSignals():
        assert signal.getsignal(signal.SIGTERM) != before
    assert signal.getsignal(signal.SIGTERM) == before
    inactive = StopSignals()
    inactive.check()
    with inactive.interruptible():
        pass
