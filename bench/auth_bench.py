"""What signing costs on the lockstep's hot path: typed publish against serialise + sign + publish bytes.

Per agents process and step the batch transport publishes one
``CommandBatch`` and reads one ``ObservationBatch``; the world publishes one
``ObservationBatch`` and reads one ``CommandBatch`` per agents process; each
robot publishes its few knowledge messages. This times, side by side in one
process and interleaved round by round (so other jobs on the machine
disturb both alike), for real messages of the study's 50-robot trial:

* publish: ``publisher.publish(message)`` (rclpy serialises in C) against
  ``SignedPublisher.publish(message)`` (``serialize_message``, pad, BLAKE2b,
  ``publisher.publish(bytes)``), each publisher with a matched subscription
  (not spun: DDS still delivers into its history);
* read: ``deserialize_message`` alone against the size + code check and
  then ``deserialize_message`` (what a checked raw subscription adds to what
  rclpy does for a typed one).

Prints microseconds per message (median of the rounds) and the ratios.
With ``--trials K`` it also runs the demo trial (10 robots, two agents
processes, the batch transport, no recorder) K times with a trial key and K
times without (unauthenticated: typed publishing), alternately, and prints
the world's iterations per second of each and the ratio of the medians:
what the codes cost a whole lockstep step.

Run: ``source scripts/env.sh && python bench/auth_bench.py [--rounds 30] [--count 200] [--trials 3]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from functools import partial
from pathlib import Path


def messages(config: Path, condition: str) -> dict[str, object]:
    from ephem_core.batch import CommandBatch
    from ephem_core.config.experiment import load_experiment
    from ephem_core.messages import Command, KnowledgeResponse
    from ephem_core.ros import batch_convert, convert
    from ephem_world.lockstep import WorldRunner

    spec = load_experiment(config).spec(condition)
    runner = WorldRunner(spec.world, spec.seed, spec.stop_at_delivered)
    n = len(spec.kinds)
    runner.sense(0, 0)
    runner.end(0, [Command(0, 0.5, 0.1, 0, -1, 0)] * n)
    batch = runner.sense(1, 3)
    batch.knowledge_sent = [0] * n
    half = list(range(n // 2))
    commands = CommandBatch.of(1, "agents_0_24", half, [Command(1, 0.5, 0.1, 0, -1, 1) for _ in half])
    subtree = "ephem/1 seq(sense(colour=R),sel(deliver(colour=R,radius=0.75,x=1.5,y=1.5),fetch(colour=R,reach=0.25)))"
    return {
        f"ObservationBatch ({n} robots)": batch_convert.observation_batch_to_ros(batch),
        f"CommandBatch ({len(half)} robots)": batch_convert.command_batch_to_ros(commands),
        "KnowledgeResponse": convert.response_to_ros(KnowledgeResponse(1, 1, 3, "robot_49", "robot_3", 1.0, 2.0, 0,
                                                                       subtree)),
    }


def trial_rate(config: Path, condition: str, iterations: int, env: dict[str, str]) -> float:
    """Iterations per second the world reports for one hand-started trial."""
    import re
    import subprocess

    common = ["--config", str(config), "--condition", condition, "--iterations", str(iterations)]
    agents = [subprocess.Popen([sys.executable, "-m", "ephem_agent.agents_main", *common, "--robots", group],
                               env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
              for group in ("0-4", "5-9")]
    world = subprocess.run([sys.executable, "-m", "ephem_world.world_main", *common], env=env,
                           capture_output=True, text=True, timeout=600)
    for process in agents:
        process.wait(60)
    found = re.search(r"finished \d+ iterations in [0-9.]+ s, ([0-9.]+) it/s", world.stderr)
    if found is None:
        raise SystemExit(f"the trial did not finish: {world.stderr[-500:]}")
    return float(found.group(1))


def check_and_read(key: bytes, topic: bytes, data: bytes, msg_type: type) -> object:
    """What a reader of a signed topic does with each sample: check the signature, then deserialise."""
    from rclpy.serialization import deserialize_message

    from ephem_core import trial_key

    trial_key.problem(key, topic, data, 1 << 20)
    return deserialize_message(data, msg_type)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", type=Path, default=Path(__file__).resolve().parents[1] / "config" / "study.yaml")
    parser.add_argument("--condition", default="T5K")
    parser.add_argument("--rounds", type=int, default=30)
    parser.add_argument("--count", type=int, default=200, help="messages per round and way")
    parser.add_argument("--trials", type=int, default=0, help="demo trials with and without a key (0: none)")
    parser.add_argument("--trial-iterations", type=int, default=2000)
    args = parser.parse_args()

    import rclpy
    from rclpy.serialization import deserialize_message, serialize_message

    from ephem_core import trial_key
    from ephem_core.domain_ids import pick_free, try_lock
    from ephem_core.ros import auth
    from ephem_core.ros.qos import reliable

    key = trial_key.new_key()
    domain = pick_free()
    lock = try_lock(domain)  # held to the end: no test or trial lands on this domain meanwhile
    if True:
        rclpy.init(args=["auth_bench"], domain_id=domain)
        node = rclpy.create_node("auth_bench")
        reader = rclpy.create_node("auth_bench_reader")
        profile = reliable(16)
        print(f"{'message':28} {'bytes':>7} {'typed µs':>9} {'signed µs':>9} {'ratio':>6} {'deser µs':>9} "
              f"{'check+deser µs':>14} {'ratio':>6}")
        for label, message in messages(args.config, args.condition).items():
            msg_type = type(message)
            topic = f"/bench/{msg_type.__name__}"
            typed = node.create_publisher(msg_type, topic + "_typed", profile)
            signed = auth.SignedPublisher(node.create_publisher(msg_type, topic + "_signed", profile), key)
            for name in ("_typed", "_signed"):
                reader.create_subscription(msg_type, topic + name, lambda m: None, profile, raw=True)
            deadline = time.monotonic() + 10
            while (typed.get_subscription_count() < 1 or signed.get_subscription_count() < 1) \
                    and time.monotonic() < deadline:
                time.sleep(0.05)
            data = trial_key.sign(key, signed.topic, serialize_message(message))
            costs: dict[str, list[float]] = {"typed": [], "signed": [], "deser": [], "check": []}
            for _ in range(args.rounds):
                for way, run in (("typed", partial(typed.publish, message)),
                                 ("signed", partial(signed.publish, message)),
                                 ("deser", partial(deserialize_message, data, msg_type)),
                                 ("check", partial(check_and_read, key, signed.topic, data, msg_type))):
                    start = time.perf_counter()
                    for _ in range(args.count):
                        run()
                    costs[way].append((time.perf_counter() - start) / args.count * 1e6)
            med = {way: statistics.median(values) for way, values in costs.items()}
            print(f"{label:28} {len(data):7d} {med['typed']:9.1f} {med['signed']:9.1f} "
                  f"{med['signed'] / med['typed']:6.2f} {med['deser']:9.1f} {med['check']:14.1f} "
                  f"{med['check'] / med['deser']:6.2f}")
        node.destroy_node()
        reader.destroy_node()
        rclpy.try_shutdown()
    if args.trials:
        import os

        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        env.pop(trial_key.KEY_ENV, None)
        demo = Path(__file__).resolve().parents[1] / "config" / "demo.yaml"
        rates: dict[str, list[float]] = {"signed": [], "unsigned": []}
        for _ in range(args.trials):
            rates["signed"].append(trial_rate(demo, "demo", args.trial_iterations,
                                              dict(env, **{trial_key.KEY_ENV: trial_key.key_text(key)})))
            rates["unsigned"].append(trial_rate(demo, "demo", args.trial_iterations, env))
        signed_rate, unsigned_rate = (statistics.median(rates[k]) for k in ("signed", "unsigned"))
        print(f"demo trial, {args.trial_iterations} iterations: with a key {rates['signed']} it/s, without "
              f"{rates['unsigned']} it/s; median ratio (with / without) {signed_rate / unsigned_rate:.3f}")
    if lock is not None:
        import os

        os.close(lock)
    return 0


if __name__ == "__main__":
    sys.exit(main())
