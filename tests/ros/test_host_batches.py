"""A host logs the first malformed observation batch, whatever it refused before (no DDS: the handler alone)."""

from __future__ import annotations

from types import SimpleNamespace

from ephem_agent.host_node import AgentsHost
from ephem_interfaces import msg as ros


def test_the_first_malformed_batch_is_logged_after_a_refused_knowledge_message():
    logged: list[str] = []
    refused: list[str] = []
    robot = SimpleNamespace(brain=SimpleNamespace(refuse=lambda reason, count: refused.append(reason)))
    host = SimpleNamespace(robots=[robot], step=0, greeted=True, short=list, n_robots=3, bad_batches=0,
                           logger=SimpleNamespace(warning=logged.append))
    AgentsHost.refuse(host, "transport: bad or missing authentication code")  # type: ignore[arg-type]
    malformed = ros.ObservationBatch(step=1)  # no robot's arrays, for 3 robots
    AgentsHost.on_batch(host, malformed)  # type: ignore[arg-type]
    AgentsHost.on_batch(host, malformed)  # type: ignore[arg-type]
    assert refused == ["transport: bad or missing authentication code"]
    assert len(logged) == 1, logged
    assert logged[0].startswith("observation batch for step 1: "), logged
    assert host.bad_batches == 2
