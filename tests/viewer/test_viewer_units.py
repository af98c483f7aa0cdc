"""The viewer's parts without a browser: markers, the view model, the HTTP server, the CLI and the movie."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import urllib.error
import urllib.request
from pathlib import Path

import pytest

from ephem_core.arena import ArenaGeometry
from ephem_core.messages import KnowledgeQuery, KnowledgeState, WorldState
from ephem_world import markers as mk
from entry_points import run_entry_point

from .helpers import ROOT


def small_state() -> WorldState:
    # 3 robots; robot 1 carries target 2 (GREEN); target 3 delivered.
    return WorldState(
        step=200,
        robot_pose=[1.0, 1.0, 0.0, 4.0, 4.0, 1.57, 7.0, 2.0, 3.14],
        carrying=[-1, 2, -1],
        target_xy=[2.0, 2.0, 3.0, 3.0, 4.0, 4.0, 5.0, 5.0, 6.0, 6.0],
        target_colours=[0, 0, 1, 2, 3],
        target_status=[0, 0, 1, 2, 0],
        delivered=[0, 0, 1, 0],
    )


# ---------------------------------------------------------------- markers


def test_markers_of_a_world_state():
    arena = ArenaGeometry(8.0, 8.0, 2.0)
    out = mk.build_markers(small_state(), arena, known_masks=[0b1111, 0b0001, 0], learned_masks=[0, 0b0001, 0])
    assert out[0]["action"] == mk.DELETEALL
    by_ns: dict[str, list[dict]] = {}
    for m in out[1:]:
        by_ns.setdefault(m["ns"], []).append(m)
    assert len(by_ns["ephem/arena"][0]["points"]) == 5
    zones = by_ns["ephem/zones"]
    assert [z["position"][:2] for z in zones] == [(1.0, 1.0), (7.0, 1.0), (7.0, 7.0), (1.0, 7.0)]
    assert [z["color"][:3] for z in zones] == list(mk.TARGET_RGB)
    # Free targets only, one sphere list per colour: 2 red, 0 green (carried), 0 yellow (delivered), 1 blue.
    assert [len(t["points"]) for t in by_ns["ephem/targets"]] == [2, 0, 0, 1]
    robots = by_ns["ephem/robots"]
    assert len(robots) == 3
    assert all(r["type"] == mk.CYLINDER for r in robots)
    assert [r["color"][:3] for r in robots] == [mk.KNOWLEDGE_RGB[4], mk.KNOWLEDGE_RGB[1], mk.KNOWLEDGE_RGB[0]]
    assert [r["position"][:2] for r in robots] == [(1.0, 1.0), (4.0, 4.0), (7.0, 2.0)]
    carried = by_ns["ephem/carried"]
    assert len(carried) == 1
    assert carried[0]["id"] == 1
    assert carried[0]["color"][:3] == mk.TARGET_RGB[1]
    assert by_ns["ephem/learned"][0]["points"] == [(4.0, 4.0, 0.22)]
    assert "Knowledge 41.7 %" in by_ns["ephem/label"][0]["text"]
    assert "delivered 1/5" in by_ns["ephem/label"][0]["text"]


def test_marker_array_message_and_innate_masks():
    pytest.importorskip("visualization_msgs")
    from visualization_msgs.msg import Marker

    specs = mk.build_markers(small_state(), ArenaGeometry(8.0, 8.0, 2.0), [1, 2, 3])
    array = mk.to_marker_array(specs)
    assert len(array.markers) == len(specs)
    assert array.markers[0].action == Marker.DELETEALL
    cylinders = [m for m in array.markers if m.type == Marker.CYLINDER]
    assert len(cylinders) == 3
    assert {m.header.frame_id for m in cylinders} == {"map"}
    assert cylinders[1].pose.position.x == 4.0
    assert cylinders[1].color.a == 1.0
    assert mk.innate_mask("M") == 0b1111
    assert mk.innate_mask("G") == 0b0010
    assert mk.innate_mask("I") == 0


class FakeNode:
    """What MarkerPublisher asks of the world node: a publisher and its subscriptions."""

    def __init__(self):
        self.subscriptions = {}
        self.published = []

    def create_publisher(self, msg_type, topic, qos):
        node = self

        class Publisher:
            def get_subscription_count(self):
                return 1

            def publish(self, message):
                node.published.append(message)

        return Publisher()

    def create_subscription(self, msg_type, topic, callback, qos):
        self.subscriptions[topic] = (msg_type, callback, qos)


def test_markers_know_what_the_brains_state_says():
    """The markers' knowledge is the brain's own KnowledgeState (latched), never the tree's display text."""
    pytest.importorskip("visualization_msgs")
    from types import SimpleNamespace

    from ephem_core.ros import convert, qos
    from ephem_interfaces.msg import KnowledgeState as RosKnowledgeState

    spec = SimpleNamespace(world=SimpleNamespace(arena=ArenaGeometry(8.0, 8.0, 2.0), robot_radius=0.15),
                           kinds=("I", "G", "M"), robot_names=("robot_0", "robot_1", "robot_2"))
    node = FakeNode()
    publisher = mk.MarkerPublisher(node, spec)
    # relative names: in the node's namespace (ephem_core.topics)
    assert sorted(node.subscriptions) == ["robot_0/knowledge/latest", "robot_1/knowledge/latest",
                                          "robot_2/knowledge/latest"]
    msg_type, callback, profile = node.subscriptions["robot_1/knowledge/latest"]
    assert msg_type is RosKnowledgeState
    assert profile == qos.LATCHED
    assert publisher.known == [0, 0b0010, 0b1111]  # innate, before any state
    state = KnowledgeState(step=40, robot="robot_1", kind="G", innate_mask=0b0010, learned_mask=0b1001,
                           learned_at=[40, -1, -1, 12], event="graft", event_colour=0, reason="",
                           queries_sent=2, responses_sent=0, grafted=2, forgotten=0, evicted=0, rejected=0,
                           duplicates=0)
    callback(convert.state_to_ros(state))
    assert publisher.known == [0, 0b1011, 0b1111]
    publisher.publish(small_state())
    cylinders = [m for m in node.published[-1].markers if m.ns == "ephem/robots"]
    assert [round(m.color.r, 2) for m in cylinders] == [round(mk.KNOWLEDGE_RGB[n][0], 2) for n in (0, 3, 4)]


@pytest.mark.subprocess
def test_markers_and_view_model_import_without_rclpy():
    code = ("import sys, ephem_world.markers, ephem_analysis.view_model, ephem_analysis.view_server, "
            "ephem_analysis.movie\n"
            "print(','.join(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'ephem_interfaces', 'visualization_msgs'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60,
                         env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    assert out.stdout.strip() == ""


# ------------------------------------------------------------- view model


def test_view_model_queries_and_knowledge():
    from ephem_analysis.view_model import ViewModel

    model = ViewModel(["I", "I", "M"], query_timeout=50)
    # Joined midway: robot 1's latched latest state is all we have of it.
    model.knowledge_state(KnowledgeState(150, "robot_1", "I", 0, 0b1000, [-1, -1, -1, 120], "graft", 3, "",
                                         1, 0, 1, 0, 0, 0, 0))
    model.query(KnowledgeQuery(10, 1, 0, "robot_0", 1.0, 1.0, 2))
    model.query(KnowledgeQuery(10, 2, 1, "robot_0", 1.0, 1.0, 0))
    frame = model.frame(small_state())  # step 200 is past both timeouts
    assert [r[6] for r in frame["robots"]] == [0, 0, 0]
    model.query(KnowledgeQuery(201, 1, 2, "robot_0", 1.0, 1.0, 2))
    model.query(KnowledgeQuery(201, 2, 3, "robot_0", 1.0, 1.0, 0))
    state = KnowledgeState(205, "robot_0", "I", 0, 0b0100, [-1, -1, 205, -1], "graft", 2, "", 2, 0, 1, 0, 0, 0, 0)
    model.knowledge_state(state)
    later = small_state()
    later.step = 210
    frame = model.frame(later)
    robots = frame["robots"]
    assert robots[0][3:5] == [0b0100, 0b0100]
    assert robots[0][6] == 0b0001  # yellow grafted: only red still asked
    assert robots[1][3:5] == [0b1000, 0b1000]  # from its latched state
    assert robots[2][3:5] == [0b1111, 0]  # innate
    assert robots[1][5] == 1  # robot 1 carries a green target
    assert robots[0][5] == 255
    assert frame["knowledge_pct"] == pytest.approx(100 * 6 / 12)
    assert frame["robots_knowing"] == [0, 2, 0, 0, 1]
    assert [t[2] for t in frame["targets"]] == [0, 0, 3]
    # The latched copy of an older state, read late, changes nothing.
    model.knowledge_state(KnowledgeState(12, "robot_0", "I", 0, 0, [-1] * 4, "spawn", 255, "", 0, 0, 0, 0, 0, 0, 0))
    assert model.known()[0] == 0b0100


def test_view_model_survives_a_malformed_world_state():
    from ephem_analysis.view_model import ViewModel

    model = ViewModel(["I", "M"], query_timeout=50)
    bad = WorldState(step=5, robot_pose=[1.0, 1.0], carrying=[7], target_xy=[1.0, 2.0, 3.0],
                     target_colours=[0, 9, 1], target_status=[0, 0], delivered=[0, 0, 0, 0])
    frame = model.frame(bad)
    assert frame["robots"] == []
    assert frame["targets"] == [[1.0, 2.0, 0]]
    model.knowledge_state(KnowledgeState(6, "robot_99", "I", 1, 1, [-1] * 4, "graft", 0, "", 0, 0, 0, 0, 0, 0, 0))
    assert model.known() == [0, 0b1111]


def test_bag_frames_agree_with_the_analysis(five_robot_bag):
    from ephem_analysis.bags import read_bag
    from ephem_analysis.view_model import load_bag

    meta, frames, steps = load_bag(five_robot_bag)
    # a state every 10 steps, and the last step's (1499): the world publishes its final state
    assert steps == 1500
    assert len(frames) == 151
    assert frames[-1]["step"] == 1499
    assert meta["robots"] == [f"robot_{i}" for i in range(5)]
    assert meta["kinds"] == "IIIIM"
    assert meta["arena"] == {"width": 8.0, "height": 8.0, "zone_size": 2.0}
    rows = read_bag(five_robot_bag, sample_period=1).rows
    for frame in frames:  # frame of step s = the state after step s = analysis row s + 1
        row = rows[frame["step"] + 1]
        assert frame["knowledge_pct"] == pytest.approx(row["knowledge_pct"]), frame["step"]
        assert frame["delivered"] == row["delivered"]
        assert frame["robots_knowing"] == [row[f"robots_knowing_{k}"] for k in range(5)]
        assert len(frame["robots"]) == 5
    assert any(r[6] for f in frames for r in f["robots"]), "no open query drawn in the whole trial"


# ----------------------------------------------------------------- server


def test_server_routes_and_loopback_only():
    from ephem_analysis.view_server import FrameStore, ViewServer

    store = FrameStore({"mode": "replay", "name": "t"}, lambda: {"state": "x"})
    store.extend([{"step": s} for s in range(5)])
    server = ViewServer(store, port=0)
    assert server.server_address[0] == "127.0.0.1"
    server.start()
    try:
        def get(path: str, host: str | None = None):
            request = urllib.request.Request(server.url.rstrip("/") + path)
            if host:
                request.add_header("Host", host)
            with urllib.request.urlopen(request, timeout=10) as response:
                return response.status, response.headers.get("Content-Type"), response.read()

        status, kind, body = get("/")
        assert status == 200
        assert kind.startswith("text/html")
        assert b"static/view.js" in body
        assert b"http" not in body.replace(b"http-equiv", b"")  # no external asset
        assert get("/static/view.js")[1].startswith("text/javascript")
        data = json.loads(get("/api/frames?from=3")[2])
        assert data["frames"] == [{"step": 3}, {"step": 4}]
        assert data["next"] == 5
        assert data["status"] == {"mode": "replay", "frames": 5, "state": "x"}
        assert json.loads(get("/api/meta")[2])["name"] == "t"
        for path, code in (("/static/../view_server.py", 404), ("/nothing", 404), ("/api/frames?from=x", 400)):
            with pytest.raises(urllib.error.HTTPError) as error:
                get(path)
            assert error.value.code == code
        with pytest.raises(urllib.error.HTTPError) as error:
            get("/api/meta", host="attacker.example:80")
        assert error.value.code == 403
    finally:
        server.shutdown()
        server.server_close()


def test_static_page_uses_no_external_asset():
    static = ROOT / "src" / "ephem_analysis" / "ephem_analysis" / "static"
    for name in ("index.html", "view.js", "view.css"):
        text = (static / name).read_text()
        assert "http://" not in text, name
        assert "https://" not in text, name
        assert "//cdn" not in text, name


# -------------------------------------------------------------------- CLI


@pytest.mark.parametrize(("args", "message"), [
    ([], "give --config"),
    (["--bag", "/nonexistent/bag"], "/nonexistent/bag: no such bag"),
    (["--bag", "x", "--config", "config/demo.yaml"], "give one of them"),
    (["--config", "config/demo.yaml", "--port", "70000"], "--port: must be in 0..65535"),
])
def test_view_cli_errors(args, message, monkeypatch):
    monkeypatch.chdir(ROOT)  # the configs are named relative to the checkout
    result = run_entry_point("ephem_analysis.view_main", args)  # main(argv), in this process
    assert result.returncode == 2, result.stderr
    assert message in result.stderr, result.stderr
    assert "Traceback" not in result.stderr, result.stderr


# ------------------------------------------------------------------ movie


def test_analyze_movie_writes_a_gif(five_robot_bag, tmp_path, artifact):
    from PIL import Image

    from ephem_analysis.analyze_main import main

    out = tmp_path / "movie.gif"
    assert main(["--movie", str(out), "--movie-frames", "6", "--quiet", str(five_robot_bag)]) == 0
    with Image.open(out) as gif:
        assert gif.n_frames == 6
        assert gif.size == (768, 464)  # 9.6 x 5.8 in at 80 dpi: the legend below
    artifact(out, "viewer-movie.gif")
    assert main(["--movie", str(tmp_path / "movie.avi"), str(five_robot_bag)]) == 2
    assert main(["--movie", str(out), str(tmp_path)]) == 2  # no bag there


def test_movie_draws_the_web_views_legend(five_robot_bag):
    """One legend text (ephem_analysis.legend) for both: the page gets it in its metadata, the movie draws it."""
    from matplotlib.figure import Figure

    from ephem_analysis.legend import LEGEND
    from ephem_analysis.movie import add_legend
    from ephem_analysis.view_model import load_bag

    meta, _, _ = load_bag(five_robot_bag)
    assert meta["legend"] == LEGEND
    page = (ROOT / "src" / "ephem_analysis" / "ephem_analysis" / "static" / "view.js").read_text()
    assert "lg.marks.join" in page
    assert "thick black rim" not in page  # the page holds no legend text of its own
    fig = Figure()
    add_legend(fig)
    drawn = [t.get_text() for t in fig.texts] + [t.get_text() for lg in fig.legends for t in lg.get_texts()]
    drawn += [lg.get_title().get_text() for lg in fig.legends]
    flat = " ".join(" ".join(drawn).split())
    for text in [LEGEND["robots"], LEGEND["targets"], *LEGEND["target_names"], *LEGEND["marks"]]:
        assert text in flat, text
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["0", "1", "2", "3", "4"]


def test_pick_frames_keeps_ends():
    from ephem_analysis.movie import pick_frames

    frames = [{"step": s} for s in range(0, 1000, 10)]
    picked = pick_frames(frames, 7)
    assert len(picked) == 7
    assert picked[0]["step"] == 0
    assert picked[-1]["step"] == 990
    assert pick_frames(frames, None) == frames
    assert pick_frames(frames[:3], 10) == frames[:3]


def test_setup_installs_the_page_and_the_entry_point():
    setup = (ROOT / "src" / "ephem_analysis" / "setup.py").read_text()
    assert "view = ephem_analysis.view_main:entry_point" in setup
    assert "static/*.js" in setup
    assert Path(ROOT / "scripts" / "install-chromium").stat().st_mode & 0o111


def test_view_model_tells_direct_passive_and_buffered_learning_apart():
    from ephem_analysis.view_model import ViewModel

    def knowledge(step, event, colour, reason, learned, **counters):
        base = {"queries_sent": 0, "responses_sent": 0, "grafted": 0, "forgotten": 0, "evicted": 0, "rejected": 0, "duplicates": 0}
        base.update(counters)
        return KnowledgeState(step, "robot_0", "I", 0, learned, [-1] * 4, event, colour, reason, **base)

    model = ViewModel(["I", "I", "M"], query_timeout=50)
    model.knowledge_state(knowledge(10, "graft", 0, "direct", 0b0001, grafted=1, learned_direct=1))
    model.knowledge_state(knowledge(11, "graft", 1, "passive", 0b0011, grafted=2, learned_direct=1,
                                    learned_passive=1))
    model.knowledge_state(knowledge(12, "buffer", 2, "", 0b0011, grafted=2, learned_direct=1, learned_passive=1,
                                    overheard=1, buffer_mask=0b1100))
    model.knowledge_state(knowledge(13, "graft", 3, "buffered", 0b1011, grafted=3, learned_direct=1,
                                    learned_passive=1, learned_buffered=1, overheard=1, buffer_mask=0b0100))
    frame = model.frame(small_state())
    learned, passive, buffered, buffer = frame["robots"][0][4], *frame["robots"][0][7:10]
    assert (learned, passive, buffered, buffer) == (0b1011, 0b0010, 0b1000, 0b0100)
    assert frame["learned_by"] == [1, 1, 1]
    # Forgetting the passive colour clears its mark.
    model.knowledge_state(knowledge(300, "forget", 1, "", 0b1001, grafted=3, forgotten=1, learned_direct=1,
                                    learned_passive=1, learned_buffered=1, overheard=1, buffer_mask=0b0100))
    later = small_state()
    later.step = 301
    assert model.frame(later)["robots"][0][7] == 0
