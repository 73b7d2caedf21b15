"""The FastAPI app of `hdes serve`: one web page and a JSON API over `hdes.perception.Perception`.

    GET  /          the page (static/index.html): upload an image or a video, or use the webcam
    GET  /health    {"status": "ok", "model", "backend", "device", "version"}
    POST /predict   multipart field `image` -> the frame's JSON line (people, latency_ms, ...);
                    ?depth=true adds depth_png (16-bit PNG, millimetres), ?mask=true mask_png (8-bit PNG,
                    k = person k), ?annotated=true annotated (JPEG: annotated frame | colourised depth),
                    each as a data URL
    WS   /ws        binary JPEG/PNG frames in, one JSON answer per frame (as /predict?annotated=true);
                    people are tracked over the connection's frames

Bad uploads get a 4xx answer {"detail": "<one line>"}; the server keeps running.
"""

from __future__ import annotations

import base64
import io
import threading
import time
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path

import cv2
import numpy as np

from .. import __version__
from ..data.format import depth_to_png
from ..perception.perceive import Perception, PerceptionConfig
from ..perception.pipeline import frame_record
from ..perception.sources import Frame
from ..visualize import annotate

try:
    import python_multipart  # noqa: F401  (the upload forms)
    from fastapi import FastAPI, File, Query, UploadFile, WebSocket, WebSocketDisconnect
    from fastapi.concurrency import run_in_threadpool
    from fastapi.exceptions import RequestValidationError
    from fastapi.responses import HTMLResponse, JSONResponse
except ImportError:
    raise ImportError("hdes serve needs FastAPI: pip install 'hdes[serve]'") from None


@dataclass(frozen=True)
class ServeConfig:
    perception: PerceptionConfig = PerceptionConfig()
    max_upload_mb: float = 20.0  # larger uploads get 413
    max_pixels: int = 4096 * 4096  # larger images get 413 (before they are decoded)
    min_side_px: int = 16  # smaller images get 400
    jpeg_quality: int = 85  # of the annotated frames sent back


class UploadError(ValueError):
    """An upload that cannot be used: the HTTP status and one line saying why."""

    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status = status


def decode_image(data: bytes, name: str, config: ServeConfig) -> np.ndarray:
    """Uploaded bytes -> (H, W, 3) uint8 RGB, or UploadError (413 too large, 400 not a usable image)."""
    from PIL import Image, UnidentifiedImageError

    if len(data) > config.max_upload_mb * 1e6:
        raise UploadError(413, f"{name}: {len(data) / 1e6:.1f} MB is over the {config.max_upload_mb:g} MB limit")
    if not data:
        raise UploadError(400, f"{name}: the upload is empty")
    try:
        image = Image.open(io.BytesIO(data))
        width, height = image.size
        if width * height > config.max_pixels:
            raise UploadError(413, f"{name}: {width}x{height} pixels is over the limit of {config.max_pixels} "
                                   f"pixels; send a smaller image")
        if min(width, height) < config.min_side_px:
            raise UploadError(400, f"{name}: {width}x{height} pixels is too small; send at least "
                                   f"{config.min_side_px} pixels a side")
        rgb = np.array(image.convert("RGB"))  # writable, contiguous
    except UploadError:
        raise
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError, Image.DecompressionBombError) as error:
        reason = "not an image" if isinstance(error, UnidentifiedImageError) else f"unreadable ({error})"
        raise UploadError(400, f"{name}: {reason}; send a PNG, JPEG, BMP, TIFF or WebP image") from None
    return rgb


def _data_url(array: np.ndarray, suffix: str, mime: str, quality: int | None = None) -> str:
    params = [cv2.IMWRITE_JPEG_QUALITY, quality] if quality else []
    if array.ndim == 3:
        array = cv2.cvtColor(array, cv2.COLOR_RGB2BGR)
    ok, encoded = cv2.imencode(suffix, array, params)
    if not ok:
        raise RuntimeError(f"could not encode a {suffix} image")
    return f"data:{mime};base64," + base64.b64encode(encoded.tobytes()).decode()


class Analyser:
    """One model shared by every request (one frame at a time), one Perception per stream."""

    def __init__(self, predictor, config: ServeConfig):
        self.predictor, self.config = predictor, config
        self.lock = threading.Lock()

    def perception(self, track: bool) -> Perception:
        return Perception(self.predictor, replace(self.config.perception, track=track))

    def __call__(self, perception: Perception, frame: Frame, *, depth: bool = False, mask: bool = False,
                 annotated: bool = False, fps: float | None = None) -> dict:
        """One frame -> its JSON line, plus the pictures asked for as data URLs (fps: drawn when given)."""
        with self.lock:
            start = time.perf_counter()
            result = perception(frame.rgb, frame.timestamp_s)
            latency_ms = (time.perf_counter() - start) * 1000
        answer = frame_record(frame, result.people, latency_ms, frame.rgb.shape, result.plane)
        height, width = frame.rgb.shape[:2]
        if depth:
            depth_m = result.prediction.to_frame().depth_m
            answer["depth_png"] = _data_url(depth_to_png(depth_m), ".png", "image/png")
        if mask:
            instances = cv2.resize(result.instances.astype(np.uint8), (width, height),
                                   interpolation=cv2.INTER_NEAREST)
            answer["mask_png"] = _data_url(instances, ".png", "image/png")
        if annotated:
            panel = annotate(frame.rgb, result.prediction.depth_m, result.instances, result.people, fps,
                             self.predictor.info.max_depth_m)
            answer["annotated"] = _data_url(panel, ".jpg", "image/jpeg", self.config.jpeg_quality)
        return answer


def create_app(predictor, config: ServeConfig = ServeConfig()):
    """The FastAPI app serving `predictor` (a `hdes.Predictor`)."""
    analyse = Analyser(predictor, config)
    page = resources.files("hdes.serve").joinpath("static/index.html").read_text()
    app = FastAPI(title="hdes", version=__version__,
                          description="Each person's distance from one RGB camera (HDES-Net).")

    @app.middleware("http")
    async def refuse_large_bodies(request, call_next):
        length = request.headers.get("content-length")
        if length and length.isdigit() and int(length) > config.max_upload_mb * 1e6 + 64_000:  # form overhead
            return JSONResponse({"detail": f"the upload ({int(length) / 1e6:.1f} MB) is over the "
                                           f"{config.max_upload_mb:g} MB limit"}, status_code=413)
        return await call_next(request)

    @app.exception_handler(RequestValidationError)
    async def one_line_validation_error(request, error: RequestValidationError):
        problems = "; ".join(f"{'.'.join(str(p) for p in e['loc'][1:]) or e['loc'][0]}: {e['msg']}"
                             for e in error.errors())
        return JSONResponse({"detail": f"{request.method} {request.url.path}: {problems}; send the image as "
                                       f"the multipart form field 'image'"}, status_code=422)

    @app.exception_handler(UploadError)
    async def upload_error(request, error: UploadError):
        return JSONResponse({"detail": str(error)}, status_code=error.status)

    @app.get("/", response_class=HTMLResponse)
    def index() -> str:
        return page

    @app.get("/health")
    def health() -> dict:
        return {"status": "ok", "model": predictor.info.model, "backend": predictor.backend.name,
                "device": str(getattr(predictor.backend, "device", "cpu")), "version": __version__}

    @app.post("/predict")
    async def predict(image: UploadFile = File(..., description="a PNG, JPEG, BMP, TIFF or WebP image"),
                      depth: bool = Query(False, description="add depth_png: 16-bit PNG, millimetres"),
                      mask: bool = Query(False, description="add mask_png: 8-bit PNG, k = person k"),
                      annotated: bool = Query(False, description="add annotated: JPEG, frame | depth")) -> dict:
        name = image.filename or "upload"
        kind = (image.content_type or "").split(";")[0]
        if kind and not (kind.startswith("image/") or kind == "application/octet-stream"):
            raise UploadError(415, f"{name}: {kind} is not an image type; send a PNG, JPEG, BMP, TIFF or WebP image")
        data = await image.read(int(config.max_upload_mb * 1e6) + 1)
        rgb = decode_image(data, name, config)
        frame = Frame(0, Path(name).stem, 0.0, rgb)
        return await run_in_threadpool(analyse, analyse.perception(track=False), frame, depth=depth, mask=mask,
                                       annotated=annotated)

    @app.websocket("/ws")
    async def stream(socket: WebSocket) -> None:
        await socket.accept()
        perception, start, index = analyse.perception(track=True), time.perf_counter(), 0
        try:
            while True:
                message = await socket.receive()
                if message["type"] == "websocket.disconnect":
                    return
                if message.get("bytes") is None:
                    await socket.send_json({"detail": "send each frame as one binary message (JPEG or PNG)"})
                    continue
                timestamp_s = time.perf_counter() - start
                try:
                    frame = Frame(index, f"frame_{index:06d}", timestamp_s,
                                  decode_image(message["bytes"], f"frame {index}", config))
                except UploadError as error:
                    await socket.send_json({"detail": str(error)})
                    continue
                fps = index / timestamp_s if index and timestamp_s else None
                await socket.send_json(await run_in_threadpool(analyse, perception, frame, annotated=True, fps=fps))
                index += 1
        except WebSocketDisconnect:
            return

    return app
