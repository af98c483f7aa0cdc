"""One side of a KnowledgeQuery / KnowledgeResponse exchange, as its own process.

    knowledge_peer.py responder --response JSON [--timeout S]
        Waits for a KnowledgeQuery on /knowledge/query, answers every one with
        the KnowledgeResponse whose fields are JSON (query_id and asker taken
        from the query when JSON leaves them out), and stays until the asker
        has left. Prints ``RESULT {"query": <fields of the first query>, ...}``.

    knowledge_peer.py asker --query JSON [--peer NODE] [--timeout S]
        Publishes the KnowledgeQuery whose fields are JSON, again every second
        until a KnowledgeResponse for it arrives, then waits (bounded) until
        the graph names the --peer node on both topics. Prints ``RESULT {"response":
        <its fields>, "topics": <graph>, ...}``.

Both topics are reliable with depth 64. Every wait is bounded; exit status 0
only when the exchange happened. The test compares the fields.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ephem_interfaces.msg import KnowledgeQuery, KnowledgeResponse

QUERY_TOPIC = "/knowledge/query"
RESPONSE_TOPIC = "/knowledge/response"
QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=64,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)


# `mac` is the transport's authentication code (zeros without a trial key),
# not part of the exchange this peer checks: tests/robustness/test_auth.py checks it.
TRANSPORT_FIELDS = ("mac",)


def exchange_fields(message_type) -> list[str]:
    return [name for name in message_type.get_fields_and_field_types() if name not in TRANSPORT_FIELDS]


def fields_of(message) -> dict:
    return {name: getattr(message, name) for name in exchange_fields(type(message))}


def endpoints(infos) -> list[dict]:
    return [
        {"node": info.node_name, "type": info.topic_type, "reliability": info.qos_profile.reliability.name}
        for info in infos
    ]


def spin_until(executor, done, deadline: float) -> bool:
    while not done():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=0.05)
    return True


def report(result: dict) -> None:
    print("RESULT " + json.dumps(result), flush=True)


def responder(node, executor, template: dict, deadline: float) -> int:
    publisher = node.create_publisher(KnowledgeResponse, RESPONSE_TOPIC, QOS)
    queries: list[KnowledgeQuery] = []
    pending: list[KnowledgeQuery] = []

    def on_query(query: KnowledgeQuery) -> None:
        queries.append(query)
        pending.append(query)

    subscription = node.create_subscription(KnowledgeQuery, QUERY_TOPIC, on_query, QOS)
    seen_asker = False
    answered = 0

    def done() -> bool:
        nonlocal seen_asker, answered
        while pending and publisher.get_subscription_count() > 0:
            query = pending.pop(0)
            values = {"query_id": query.query_id, "asker": query.asker, **template}
            publisher.publish(KnowledgeResponse(**values))
            answered += 1
        count = subscription.get_publisher_count()
        seen_asker = seen_asker or count > 0
        return answered > 0 and seen_asker and count == 0

    left = spin_until(executor, done, deadline)
    report(
        {
            "query": fields_of(queries[0]) if queries else None,
            "queries": len(queries),
            "answered": answered,
            "asker_left": left,
            "fields": exchange_fields(KnowledgeQuery),
        }
    )
    return 0 if answered else 1


def asker(node, executor, values: dict, peer: str | None, deadline: float) -> int:
    query = KnowledgeQuery(**values)
    responses: list[KnowledgeResponse] = []

    def on_response(response: KnowledgeResponse) -> None:
        if response.query_id == query.query_id and response.asker == query.asker:
            responses.append(response)

    publisher = node.create_publisher(KnowledgeQuery, QUERY_TOPIC, QOS)
    subscription = node.create_subscription(KnowledgeResponse, RESPONSE_TOPIC, on_response, QOS)
    matched = spin_until(
        executor,
        lambda: publisher.get_subscription_count() > 0 and subscription.get_publisher_count() > 0,
        deadline,
    )
    sent = 0
    while matched and not responses and time.monotonic() < deadline:
        publisher.publish(query)
        sent += 1
        spin_until(executor, lambda: bool(responses), min(deadline, time.monotonic() + 1.0))

    # Node names reach the graph through a discovery topic of their own,
    # a little after the endpoints: wait (bounded) until the peer's show up.
    def peer_named() -> bool:
        infos = node.get_subscriptions_info_by_topic(QUERY_TOPIC) + node.get_publishers_info_by_topic(RESPONSE_TOPIC)
        return sum(info.node_name == peer for info in infos) >= 2

    if responses and peer:
        spin_until(executor, peer_named, deadline)
    report(
        {
            "response": fields_of(responses[0]) if responses else None,
            "matched": matched,
            "sent": sent,
            "fields": exchange_fields(KnowledgeResponse),
            "topics": dict(node.get_topic_names_and_types()),
            "query_subscribers": endpoints(node.get_subscriptions_info_by_topic(QUERY_TOPIC)),
            "response_publishers": endpoints(node.get_publishers_info_by_topic(RESPONSE_TOPIC)),
        }
    )
    return 0 if responses else 1


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("role", choices=("asker", "responder"))
    parser.add_argument("--query", type=json.loads, help="asker: the query's fields")
    parser.add_argument("--response", type=json.loads, help="responder: the response's fields")
    parser.add_argument("--node-name", default=None)
    parser.add_argument("--peer", default=None, help="asker: the responder's node name, to wait for in the graph")
    parser.add_argument("--timeout", type=float, default=20.0)
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node(args.node_name or f"knowledge_{args.role}")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    deadline = time.monotonic() + args.timeout
    try:
        if args.role == "responder":
            return responder(node, executor, args.response or {}, deadline)
        return asker(node, executor, args.query or {}, args.peer, deadline)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
