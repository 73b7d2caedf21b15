"""`hdes serve`: the JSON API, the WebSocket stream and bad uploads, with FastAPI's TestClient."""

import base64

import cv2
import numpy as np
import pytest

pytest.importorskip("fastapi", reason="hdes[serve] is not installed")
from colour_model import colour_predictor, person_frame  # noqa: E402
from fastapi.testclient import TestClient  # noqa: E402

from hdes.serve.app import ServeConfig, create_app  # noqa: E402


def png(rgb: np.ndarray) -> bytes:
    return cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))[1].tobytes()


def from_data_url(url: str, flags=cv2.IMREAD_UNCHANGED) -> np.ndarray:
    header, data = url.split(",", 1)
    assert header.startswith("data:image/") and header.endswith(";base64")
    return cv2.imdecode(np.frombuffer(base64.b64decode(data), np.uint8), flags)


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app(colour_predictor(), ServeConfig(max_upload_mb=0.2, max_pixels=300 * 300))) as c:
        yield c


def test_health_and_page(client):
    health = client.get("/health").json()
    assert health["status"] == "ok" and health["backend"] == "torch"
    page = client.get("/")
    assert page.status_code == 200 and 'id="people"' in page.text and "new WebSocket" in page.text


def test_predict_people_depth_and_mask(client):
    rgb = person_frame(people=((10, 40, 2.0), (80, 110, 4.0)))
    response = client.post("/predict?depth=true&mask=true&annotated=true",
                           files={"image": ("two.png", png(rgb), "image/png")})
    assert response.status_code == 200, response.text
    answer = response.json()
    assert answer["source"] == "two" and (answer["width"], answer["height"]) == (128, 96)
    people = answer["people"]
    assert [p["distance_m"] for p in people] == [pytest.approx(2.0, abs=1e-4), pytest.approx(4.0, abs=1e-4)]
    assert [p["bbox"] for p in people] == [[10, 16, 40, 88], [80, 16, 110, 88]]
    depth_mm = from_data_url(answer["depth_png"])
    assert depth_mm.dtype == np.uint16 and depth_mm[50, 20] == 2000 and depth_mm[50, 90] == 4000
    assert depth_mm[5, 5] == 6000
    mask = from_data_url(answer["mask_png"])
    assert mask[50, 20] == 1 and mask[50, 90] == 2 and mask[5, 5] == 0
    annotated = from_data_url(answer["annotated"], cv2.IMREAD_COLOR)
    assert annotated.shape == (96, 256, 3)  # frame | colourised depth


@pytest.mark.parametrize("name, data, kind, status, message", [
    ("notes.txt", b"hello", "text/plain", 415, "notes.txt: text/plain is not an image type"),
    ("fake.png", b"this is not a png", "image/png", 400, "fake.png: not an image"),
    ("cut.png", png(person_frame())[:300], "image/png", 400, "cut.png: unreadable"),
    ("empty.png", b"", "image/png", 400, "empty.png: the upload is empty"),
    ("tiny.png", png(np.zeros((8, 8, 3), np.uint8)), "image/png", 400, "8x8 pixels is too small"),
    ("wide.png", png(np.zeros((100, 1000, 3), np.uint8)), "image/png", 413, "1000x100 pixels is over the limit"),
    ("big.bmp", b"BM" + bytes(300_000), "image/bmp", 413, "is over the 0.2 MB limit"),
])
def test_bad_uploads_get_one_clear_4xx_and_the_server_stays_up(client, name, data, kind, status, message):
    response = client.post("/predict", files={"image": (name, data, kind)})
    assert response.status_code == status
    detail = response.json()["detail"]
    assert isinstance(detail, str) and "\n" not in detail and message in detail
    assert client.post("/predict", files={"image": ("ok.png", png(person_frame()), "image/png")}).status_code == 200


def test_missing_field_is_one_line(client):
    response = client.post("/predict", files={"picture": ("x.png", png(person_frame()), "image/png")})
    assert response.status_code == 422
    assert "multipart form field 'image'" in response.json()["detail"]


def test_websocket_stream_tracks_people_and_survives_bad_frames(client):
    with client.websocket_connect("/ws") as socket:
        socket.send_text("hello")
        assert "binary message" in socket.receive_json()["detail"]
        socket.send_bytes(b"garbage")
        assert "frame 0: not an image" in socket.receive_json()["detail"]
        answers = []
        for step in range(3):
            socket.send_bytes(png(person_frame(people=((20 + 4 * step, 50 + 4 * step, 3.0 - 0.2 * step),))))
            answers.append(socket.receive_json())
    assert [a["frame"] for a in answers] == [0, 1, 2]
    assert all(a["annotated"].startswith("data:image/jpeg;base64,") for a in answers)
    tracks = {a["people"][0]["track_id"] for a in answers}
    assert len(tracks) == 1 and None not in tracks  # one person, one track over the stream
    distances = [a["people"][0]["distance_m"] for a in answers]
    assert distances[0] > distances[1] > distances[2]  # walking toward the camera


def test_cli_serve_builds_the_app_from_its_options(monkeypatch, capsys):
    import hdes.serve.server
    from hdes.cli import main

    served = {}
    monkeypatch.setattr(hdes.serve.server, "run_server", lambda app, host, port: served.update(app=app, host=host,
                                                                                               port=port))
    assert main(["serve", "--port", "8123", "--warn-distance", "1.5", "--max-upload-mb", "0.01"]) == 0
    assert "http://127.0.0.1:8123/" in capsys.readouterr().out
    assert (served["host"], served["port"]) == ("127.0.0.1", 8123)
    with TestClient(served["app"]) as client:
        assert client.get("/health").json()["model"] == "hdesnet"  # the shipped weights
        noise = np.random.default_rng(0).integers(0, 256, (96, 128, 3), dtype=np.uint8)  # ~37 kB as PNG
        response = client.post("/predict", files={"image": ("big.png", png(noise), "image/png")})
        assert response.status_code == 413 and "0.01 MB limit" in response.json()["detail"]
