"""The lossy, delaying link model: deterministic per seed, independent from step to step."""

from __future__ import annotations

from ephem_agent.link import LossyLink
from ephem_core.messages import KnowledgeQuery


def query(step: int, asker: str = "robot_3", seq: int = 1) -> KnowledgeQuery:
    return KnowledgeQuery(step, seq, step + 1, asker, 0.0, 0.0, 0)


def test_the_same_sender_and_seq_is_not_always_dropped_or_always_kept():
    """Message numbers restart every step, so each step's message needs its own draw."""
    link = LossyLink(seed=7, loss=0.5, delay=0.0, max_delay=50)
    kept = [len(link.deliver(k, [query(k)])) for k in range(400)]
    assert 120 < sum(kept) < 280
    assert link.dropped == 400 - sum(kept)


def test_loss_is_deterministic_per_seed():
    def run(seed):
        link = LossyLink(seed=seed, loss=0.3, delay=0.0, max_delay=50)
        return [len(link.deliver(k, [query(k, f"robot_{n}") for n in range(5)])) for k in range(100)]

    assert run(11) == run(11)
    assert run(11) != run(12)


def test_delayed_messages_arrive_one_to_max_delay_steps_later():
    link = LossyLink(seed=5, loss=0.0, delay=1.0, max_delay=4)
    sent = {}
    arrivals = []
    for k in range(200):
        heard = [query(k)]
        sent[(heard[0].asker, heard[0].step)] = k
        for message in link.deliver(k, heard):
            arrivals.append(k - sent[(message.asker, message.step)])
    assert link.delayed == 200
    assert arrivals
    assert set(arrivals) <= {1, 2, 3, 4}
    assert len(set(arrivals)) == 4
