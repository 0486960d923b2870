"""The HTML replay: it holds a recorded animation of hand, object, contact forces and desired pose, offline."""

import base64
import re

import pytest

from cybhand_drake.cli import main
from cybhand_drake.config import ScenarioConfig, SimulationConfig
from cybhand_drake.diagram import build_closed_loop
from cybhand_drake.errors import ResultsError
from cybhand_drake.replay import DESIRED_POSE_PATH, PUBLISH_PERIOD, attach_replay, record_replay

DURATION = 0.3  # [s]
#: The scenario replayed: the paper's, its error figures from 0.1 s on (the run is shorter than the default start-up).
SCENARIO = ScenarioConfig(simulation=SimulationConfig(settle_s=0.1))
#: Commands to the viewer are inlined as base64 msgpack in data: URLs.
COMMAND = re.compile(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)')


@pytest.fixture(scope="module")
def replay_html(tmp_path_factory):
    path = tmp_path_factory.mktemp("replay") / "replay.html"
    result, written = record_replay(SCENARIO, path, duration=DURATION)
    assert result.status == "ok" and written == path
    return path.read_text()


def _animation(html: str) -> bytes:
    commands = [base64.b64decode(c) for c in COMMAND.findall(html)]
    animations = [c for c in commands if b"set_animation" in c]
    assert len(animations) == 1, f"{len(animations)} animation commands"
    return animations[0]


def test_replay_holds_an_animation_of_every_part(replay_html):
    animation = _animation(replay_html)
    paths = set(re.findall(rb"/drake/[A-Za-z0-9_/:.+\-]+", animation))
    links = {p for p in paths if p.startswith(b"/drake/visualizer/")}
    assert b"/drake/visualizer/object/object" in links
    for finger in range(1, 5):
        for link in ("knuckle", "proximal", "distal"):
            assert f"/drake/visualizer/cybhand/finger_{finger}/{link}".encode() in links
    assert any(p.startswith(b"/drake/contact_forces/") for p in paths), "no contact-force arrows recorded"
    assert f"/drake/{DESIRED_POSE_PATH}".encode() in paths
    # Each animated path has a keyframe per published frame; msgpack keeps the "time" keys in clear.
    frames = int(DURATION / PUBLISH_PERIOD)
    assert animation.count(b"\xa4time") >= frames * (len(links) + 1)


def test_replay_opens_offline(replay_html):
    assert 1e6 < len(replay_html) < 5e6  # the inlined viewer is ~2.2 MB
    for tag in re.findall(r"<script[^>]*>", replay_html):
        assert "src" not in tag, tag
    assert "<link" not in replay_html
    fetched = re.findall(r'fetch\("([a-z]+):', replay_html)
    assert fetched and set(fetched) == {"data"}
    # Outside the inlined scripts the page names no URL at all.
    markup = re.sub(r"<script[^>]*>.*?</script>", "", replay_html, flags=re.S)
    assert not re.search(r"https?://", markup)


def test_replay_needs_an_unbuilt_loop_and_an_existing_folder(tmp_path):
    with pytest.raises(ResultsError, match="before the loop is built"):
        attach_replay(build_closed_loop(ScenarioConfig()))
    with pytest.raises(ResultsError, match="does not exist"):
        record_replay(SCENARIO, tmp_path / "missing" / "replay.html", duration=DURATION)


def test_cli_writes_the_replay_next_to_the_logs(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "--quiet", "--duration", "0.1", "--settle", "0.05", "--replay", "--out", str(out)]) == 0
    capsys.readouterr()
    assert (out / "logs.csv").is_file()
    assert b"/drake/visualizer/object/object" in _animation((out / "replay.html").read_text())
