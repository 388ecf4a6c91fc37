# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""CraneCommander.bridge_transition when a request or its answer is lost (a fake bridge)."""

import types

import pytest

from cdpc_ros.client.commander import CraneCommander


class FakeBridge:
    """Answers change_state as told; its lifecycle state as set."""

    def __init__(self, answers, states):
        self.answers, self.states, self.sent = list(answers), list(states), 0
        self._settled_state = types.MethodType(CraneCommander._settled_state, self)

    def _call(self, kind, name, request, timeout):
        self.sent += 1
        answer = self.answers.pop(0) if self.answers else None
        if answer is None:
            raise TimeoutError(f'service {name} did not answer')
        return types.SimpleNamespace(success=answer)

    def bridge_lifecycle_state(self):
        return self.states.pop(0) if len(self.states) > 1 else self.states[0]

    def spin_for(self, seconds):
        pass


def transition(fake, label='configure'):
    return CraneCommander.bridge_transition(fake, label, timeout=60.0)


def test_an_answer_goes_through():
    fake = FakeBridge([True], ['unconfigured'])
    assert transition(fake) and fake.sent == 1


def test_a_lost_answer_is_found_in_the_state_and_not_sent_again():
    fake = FakeBridge([None], ['configuring', 'inactive'])
    assert transition(fake) and fake.sent == 1


def test_a_lost_request_is_sent_again_while_the_bridge_is_where_it_was():
    fake = FakeBridge([None, True], ['unconfigured'])
    assert transition(fake) and fake.sent == 2


def test_a_bridge_that_moved_elsewhere_is_not_sent_it_again():
    fake = FakeBridge([None, None], ['inactive', 'active'])
    assert not transition(fake, 'cleanup') and fake.sent == 2


def test_no_answer_at_all_times_out():
    fake = FakeBridge([], ['unconfigured'])            # never an answer
    with pytest.raises(TimeoutError):
        CraneCommander.bridge_transition(fake, 'configure', timeout=0.05)


def test_a_bridge_still_transitioning_at_the_deadline_is_a_timeout_not_a_refusal():
    fake = FakeBridge([None], ['configuring'])          # never settles
    with pytest.raises(TimeoutError, match='did not finish configure'):
        CraneCommander.bridge_transition(fake, 'configure', timeout=0.3)


def test_the_deadline_passing_while_the_state_is_asked_is_a_timeout():
    """The race of a loaded machine: the deadline passes between the answer and the state."""
    fake = FakeBridge([], ['unconfigured'])
    states = iter(['unconfigured', None])       # seen where it was, then no state in time
    fake._settled_state = lambda deadline: next(states)
    with pytest.raises(TimeoutError):
        CraneCommander.bridge_transition(fake, 'configure', timeout=5.0)
