"""The `hdes` command line: `hdes <command> --help` for each command."""

from __future__ import annotations

import argparse
import json
import os
import sys
from dataclasses import asdict, fields
from pathlib import Path

from tqdm import tqdm

from . import __version__
from .data.format import check_writable

# FFmpeg's own lines ("moov atom not found") would come before the one line that names the file and
# the fix; read when the process first touches a video, so it is set here, and a user can still set
# it to debug a decoder
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")


def _models_command(args: argparse.Namespace) -> int:
    from .models import VARIANTS, names
    from .models.summary import parse_size, summarize

    sizes = [parse_size(s) for s in args.sizes.split(",")]
    rows = [(name, name, {}) for name in names()]
    if args.variants:
        rows += [(variant, "hdesnet", options) for variant, options in VARIANTS.items() if options]
    summaries = [summarize(label, sizes, model_name, **options)
                 for label, model_name, options in tqdm(rows, desc="measuring models", disable=True if args.json else None)]
    if args.json:
        json.dump([asdict(s) for s in summaries], sys.stdout, indent=2)
        print()
        return 0
    keys = [f"{h}x{w}" for h, w in sizes]
    header = ["model", "params (M)"] + [f"GMACs {k}" for k in keys] + [f"output {k}" for k in keys]
    table = [[s.name, f"{s.parameters / 1e6:.3f}"]
             + [f"{s.gmacs[k]:.3f}" for k in keys]
             + ["x".join(map(str, s.output_hw[k])) for k in keys] for s in summaries]
    print(_markdown_table(header, table))
    return 0


def _data_synth(args: argparse.Namespace) -> int:
    from .data.synth.generator import SynthConfig, generate

    config = SynthConfig(preset=args.preset, frames=args.frames, start=args.start, seed=args.seed,
                         width=args.width, height=args.height, min_people=args.min_people,
                         max_people=args.max_people, clean_depth=args.clean_depth,
                         sequence_length=args.sequence_length, scenario=args.scenario, randomize=args.randomize,
                         person_distance_m=args.person_distance, body_heights=args.body_heights)
    rendered = generate(config, args.out, workers=args.workers, split_by=args.split_by)
    print(f"{args.out}: {rendered} frames rendered, {config.frames - rendered} already there")
    return 0


def _data_check(args: argparse.Namespace) -> int:
    from .data.check import check_dataset

    print("\n".join(check_dataset(args.dir).lines()))
    return 0


def _data_show(args: argparse.Namespace) -> int:
    from .data.sheet import write_contact_sheet

    print(write_contact_sheet(args.dir, args.out, n=args.n, columns=args.columns))
    return 0


def _data_import(args: argparse.Namespace) -> int:
    from .data.importers import import_dataset

    intrinsics = _intrinsics(args.intrinsics) if args.intrinsics else None
    count = import_dataset(args.dataset, args.raw, args.out, depth_scale_mm=args.depth_scale, intrinsics=intrinsics,
                           person_label=args.person_label, split_by=args.split_by, seed=args.seed)
    print(f"{args.out}: {count} frames imported")
    return 0


def _data_label(args: argparse.Namespace) -> int:
    from .data.label import LabelConfig, label_dataset

    config = LabelConfig(args.score_threshold, args.mask_threshold, args.min_size, args.device)
    print(f"{args.dir}: {label_dataset(args.dir, args.weights, config)} frames labelled")
    return 0


def _floats(text: str, count: int, flag: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != count:
        raise ValueError(f"{flag} takes {count} comma-separated numbers, got {text!r}")
    return values


def _intrinsics(text: str, hfov_deg: float | None = None):
    """--intrinsics fx,fy,cx,cy -> a validated `Intrinsics`; --hfov as well is an error."""
    from .data.format import Intrinsics

    if hfov_deg is not None:
        raise ValueError("give --intrinsics or --hfov, not both")
    values = _floats(text, 4, "--intrinsics")
    try:
        return Intrinsics(*values)
    except ValueError:
        raise ValueError(f"--intrinsics {text}: fx and fy must be positive (pixels) and all four numbers "
                         f"finite") from None


def _model_options(args: argparse.Namespace) -> dict:
    """--aspp/--backbone/... shortcuts plus --model-option KEY=VALUE (JSON values, else strings)."""
    options = {}
    for item in args.model_option or []:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--model-option takes KEY=VALUE, got {item!r}")
        try:
            options[key] = json.loads(value)
        except json.JSONDecodeError:
            options[key] = None if value == "None" else value
    shortcuts = {"num_classes": args.num_classes, "backbone": args.backbone, "output_stride": args.output_stride,
                 "width_mult": args.width_mult}
    options.update({k: v for k, v in shortcuts.items() if v is not None})
    if args.aspp is not None:
        options["aspp"] = None if args.aspp == "none" else args.aspp
    if args.no_fuse:
        options["fuse"] = False
    return options


def _size(text: str | None) -> tuple[int, int] | None:
    from .models.summary import parse_size

    return parse_size(text) if text else None


def _config_fields(cls) -> list:
    """The fields of a config dataclass that are command-line flags (those with help, not cli=False)."""
    return [f for f in fields(cls) if "help" in f.metadata and f.metadata.get("cli", True)]


def _add_config_flags(parser: argparse.ArgumentParser, cls, *, overrides: bool = False) -> None:
    """One flag per field of `cls` (`--field-name`, `--no-field-name` for switches on by default).
    overrides: every default is None ("keep the preset's value")."""
    for f in _config_fields(cls):
        flag, help_text = "--" + f.name.replace("_", "-"), f.metadata["help"]
        suffix = " (default: the recipe's)" if overrides else "" if f.default is None else " (default: %(default)s)"
        if isinstance(f.default, bool) and not overrides:
            if f.default:
                parser.add_argument("--no-" + f.name.replace("_", "-"), dest=f.name, action="store_false",
                                    help=f"turn off: {help_text}")
            else:
                parser.add_argument(flag, dest=f.name, action="store_true", help=help_text)
        elif f.metadata.get("size"):
            parser.add_argument(flag, dest=f.name, type=_size, metavar="HxW", help=help_text)
        else:
            kind = float if f.default is None else type(f.default)
            parser.add_argument(flag, dest=f.name, type=kind, choices=f.metadata.get("choices"),
                                default=None if overrides else f.default, help=help_text + suffix)


def _train(args: argparse.Namespace) -> int:
    from .engine.config import Recipe, TrainConfig, resolve_recipe
    from .engine.trainer import rebuild_run, resume_config, train

    if args.resume:
        if args.resume.is_file():  # a run's fp32 weights: its folder is rebuilt first (and named on Ctrl-C)
            args.resume = rebuild_run(args.resume, args.out)
        config = resume_config(args.resume, epochs=args.epochs)
    else:
        if not args.data or not args.out:
            raise ValueError("--data and --out are required (or --resume RUN)")
        recipe = resolve_recipe(args.recipe, **{f.name: getattr(args, f.name) for f in _config_fields(Recipe)})
        config = TrainConfig(data=str(args.data), mix_data=tuple(map(str, args.mix_data)), out=str(args.out),
                             model=args.model,
                             model_options=_model_options(args), recipe=recipe, recipe_name=args.recipe,
                             init=str(args.init) if args.init else None,
                             **{f.name: getattr(args, f.name) for f in _config_fields(TrainConfig)})
    train(config, resume=bool(args.resume), stop_after_steps=args.max_steps)
    return 0


def _eval(args: argparse.Namespace) -> int:
    from .engine.evaluate import run_evaluation

    print(run_evaluation(args.ckpt, args.data, split=args.split, json_out=args.json, figures=args.figures,
                         batch_size=args.batch_size, workers=args.workers, device=args.device,
                         resize=_size(args.resize), flip_average=args.flip_average))
    return 0


def _export(args: argparse.Namespace) -> int:
    from .deploy.export import export_checkpoint

    out = export_checkpoint(args.ckpt, args.format, args.out, precision=args.precision, input_hw=_size(args.size),
                            dynamic=args.dynamic, calib=args.calib, calib_frames=args.calib_frames)
    print(f"{out}: {args.format} {args.precision}")
    return 0


def _bench_speed(args: argparse.Namespace) -> int:
    from .deploy.benchmark import PAPER_TABLES, markdown_report, run_speed_benchmark, write_report
    from .models.summary import parse_size

    models = args.models.split(",") if args.models else []
    if args.paper_tables:
        models += [label for columns in PAPER_TABLES.values() for _, label in columns]
    models = list(dict.fromkeys(models)) or ["hdesnet", "fastdepth"]
    report = run_speed_benchmark(models, args.backends.split(","), [parse_size(s) for s in args.sizes.split(",")],
                                 threads=args.threads, rounds=args.rounds, block_s=args.block_s, device=args.device)
    write_report(report, args.json, args.markdown)
    print(markdown_report(report))
    return 0


def _open_predictor(args: argparse.Namespace):
    """The Predictor of `_add_predictor_arguments`' flags."""
    from .deploy.predictor import Predictor

    return Predictor(args.model, backend=args.backend,
                     device=args.device, threads=args.threads, input_hw=_size(args.input_size),
                     flip_average=args.flip_average)


def _run(args: argparse.Namespace) -> int:
    from .perception.perceive import PerceptionConfig
    from .perception.pipeline import RunConfig, run

    intrinsics = _intrinsics(args.intrinsics, args.hfov).as_tuple() if args.intrinsics else None
    sinks = _output_sinks(args)  # before the model loads: a bad --bag or --rerun fails at once
    predictor = _open_predictor(args)
    perception = PerceptionConfig(intrinsics=intrinsics, hfov_deg=args.hfov, camera=args.camera,
                                  camera_height_m=args.camera_height, camera_pitch_deg=args.camera_pitch,
                                  warn_distance_m=args.warn_distance, warn_ttc_s=args.warn_ttc,
                                  fuse_sources=tuple(args.fuse.split(",")) if args.fuse else PerceptionConfig.fuse_sources,
                                  track=not args.no_track)
    config = RunConfig(out=args.out, perception=perception, show=args.show, json_stdout=args.json,
                       max_frames=args.max_frames, draw=not args.no_draw)
    summary = run(args.source, predictor, config, sinks=sinks)
    log = sys.stderr if args.json else sys.stdout
    report = (f"{summary.frames} frames, {summary.fps:.1f} FPS end to end, model + people "
              f"{summary.model_fps:.1f} FPS (median), {summary.skipped} unreadable, {summary.dropped} dropped")
    print(report, file=log)
    for path in summary.outputs:
        print(f"  {path}", file=log)
    if args.profile:
        print(summary.profile_table(), file=log)
    if summary.frames == 0:
        print(f"hdes run: error: {args.source}: no frame could be processed ({summary.skipped} unreadable)",
              file=sys.stderr)
        return 1
    return 0


def _output_sinks(args: argparse.Namespace) -> list:
    """--bag and --rerun: outputs of `hdes run` beside people.jsonl (hdes.outputs)."""
    sinks = []
    if args.bag:
        from .outputs.rosbag import BagWriter

        sinks.append(BagWriter(args.bag))
    if args.rerun:
        from .outputs.rerun_recording import RerunRecording

        sinks.append(RerunRecording(args.rerun))
    return sinks


def _serve(args: argparse.Namespace) -> int:
    from .perception.perceive import PerceptionConfig
    from .serve.app import ServeConfig, create_app
    from .serve.server import check_address, run_server

    check_address(args.host, args.port)  # before the model loads
    intrinsics = _intrinsics(args.intrinsics, args.hfov).as_tuple() if args.intrinsics else None
    perception = PerceptionConfig(intrinsics=intrinsics, hfov_deg=args.hfov, camera=args.camera,
                                  warn_distance_m=args.warn_distance)
    app = create_app(_open_predictor(args),
                     ServeConfig(perception=perception, max_upload_mb=args.max_upload_mb))
    print(f"hdes serve: open http://{args.host}:{args.port}/ in a browser (Ctrl-C stops)", flush=True)
    run_server(app, args.host, args.port)
    return 0


def _demo(args: argparse.Namespace) -> int:
    from .perception.demo import approach_warnings, demo
    from .perception.geometry import DISTANCE_SOURCES

    summary, score = demo(args.out, frames=args.frames, model=args.model, backend=args.backend)
    print(f"demo: {summary.frames} frames, {summary.fps:.1f} FPS end to end (model + people "
          f"{summary.model_fps:.1f} FPS) on this machine")
    for line in approach_warnings(Path(args.out) / "people.jsonl"):
        print(line)
    result = score.summary()
    if score.matched:
        errors = result["median_abs_rel"]
        sources = ", ".join(f"{name.replace('_', ' ')} {100 * errors[name]:.1f} %"
                            for name in (*DISTANCE_SOURCES, "fused") if errors[name] is not None)
        print(f"distance to each person vs ground truth: median error {100 * score.median_rel:.1f} % "
              f"(fused and smoothed; {sources}); {score.matched} of {score.person_frames} person-frames "
              f"matched, {score.false} false, {score.id_switches} ID switches")
        if result["approach_velocity_median_abs_mps"] is not None:
            print(f"approaching: speed error {result['approach_velocity_median_abs_mps']:.2f} m/s (median), "
                  f"time to contact error {100 * result['ttc_median_abs_rel']:.0f} %")
    else:
        print(f"no person matched the ground truth ({score.missed} missed)")
    print("outputs:")
    for path in summary.outputs:
        print(f"  {path}")
    return 0


def _markdown_table(header: list[str], rows: list[list[str]]) -> str:
    widths = [max(len(str(cell)) for cell in column) for column in zip(header, *rows)]
    line = lambda cells: "| " + " | ".join(str(c).ljust(w) for c, w in zip(cells, widths)) + " |"  # noqa: E731
    return "\n".join([line(header), "|" + "|".join("-" * (w + 2) for w in widths) + "|", *map(line, rows)])


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hdes",
        description="Real-time monocular human depth estimation and segmentation (HDES-Net).",
    )
    parser.add_argument("--version", action="version", version=f"hdes {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    models = commands.add_parser(
        "models", help="list the registered models with parameters, GMACs and output shapes",
        description="List every registered model: parameter count, multiply-accumulates per frame "
                    "(torch.utils.flop_counter) and output shape at each input size.",
    )
    models.add_argument("--sizes", default="224x224,240x320", help="input sizes HxW, comma separated "
                                                                   "(default: %(default)s)")
    models.add_argument("--variants", action="store_true", help="also list the paper's HDES-Net ablations "
                                                                "and backbone variants")
    models.add_argument("--json", action="store_true", help="print JSON instead of a table")
    models.set_defaults(handler=_models_command)
    _add_data_commands(commands)
    _add_train_commands(commands)
    _add_deploy_commands(commands)
    _add_run_commands(commands)
    return parser


def _add_flip_average_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--flip-average", action="store_true",
                        help="also run the network on each frame's mirror image and average the two: twice the "
                             "network's time for better distances and masks (docs/BENCHMARKS.md, flip averaging)")


def _model_help(files: str) -> str:
    """--model's help: the model files it takes, then the shipped weights' names."""
    from .deploy.predictor import DEFAULT_WEIGHTS, SHIPPED_WEIGHTS

    return f"{files}, or shipped weights: {', '.join(SHIPPED_WEIGHTS)} (default: {DEFAULT_WEIGHTS})"


def _add_predictor_arguments(parser: argparse.ArgumentParser) -> None:
    """The model, runtime and camera flags that `hdes run` and `hdes serve` share."""
    from .cameras import CAMERAS, DEFAULT_CAMERA

    parser.add_argument("--model", help=_model_help("checkpoint, .safetensors, .onnx, .xml or .engine"))
    parser.add_argument("--backend", choices=["torch", "onnxruntime", "openvino", "tensorrt"],
                        help="default: from the model file's extension")
    parser.add_argument("--device", default="cpu", help="default: %(default)s")
    parser.add_argument("--threads", type=int, help="inference threads")
    parser.add_argument("--input-size", metavar="HxW",
                        help="network input size (default: the model's, 120x160); larger finds smaller, farther "
                             "people at a quadratic cost in speed, and the depth then comes from a second pass at "
                             "the model's size (torch weights and dynamic exports)")
    _add_flip_average_argument(parser)
    parser.add_argument("--intrinsics", help="fx,fy,cx,cy in pixels of the frames")
    parser.add_argument("--hfov", type=float, help="horizontal field of view in degrees (instead of --intrinsics)")
    parser.add_argument("--camera", default=DEFAULT_CAMERA, choices=sorted(CAMERAS),
                        help="camera preset used when neither --intrinsics nor --hfov is given: its focal length "
                             "scaled to the frame width (default: %(default)s, Kinect v1, 63 degrees)")


def _add_run_commands(commands) -> None:
    r = commands.add_parser(
        "run", help="depth, person masks and each person's distance on images, videos or a camera",
        description="Run the model on SOURCE (an image, a folder of images, a video file or a camera index) and "
                    "report every person: track id, distance (median depth, fused with the feet on the floor "
                    "when --camera-height is given, smoothed over the track), radial velocity, time to "
                    "contact, nearest point, 3D centroid, bearing and box. Writes an annotated video (or PNGs "
                    "for images) and people.jsonl to --out; without --out or --json, one line per frame.")
    r.add_argument("source", help="image, folder, video file or camera index (0, 1, ...)")
    _add_predictor_arguments(r)
    r.add_argument("--out", type=Path, help="folder for annotated.mp4 / annotated/*.png and people.jsonl")
    r.add_argument("--show", action="store_true", help="show the annotated frames in a window")
    r.add_argument("--json", action="store_true", help="print each frame's JSON line to stdout")
    r.add_argument("--camera-height", type=float, metavar="M",
                   help="camera height above the floor: adds distances from the floor (the network's rescaled to "
                        "put its floor on the plane, and the feet on the floor; fused, see --fuse) and from body "
                        "height (the pitch is fitted from the depth)")
    r.add_argument("--camera-pitch", type=float, metavar="DEG", help="camera tilt, down positive (with "
                                                                     "--camera-height; default: fitted)")
    r.add_argument("--fuse", metavar="SOURCES",
                   help="distance sources fused with --camera-height, comma separated: network, ground_plane, "
                        "height_prior, floor_scale (default: network,ground_plane,floor_scale; all are reported "
                        "in people.jsonl)")
    r.add_argument("--warn-distance", type=float, metavar="M", help="flag people nearer than M metres")
    r.add_argument("--warn-ttc", type=float, metavar="S",
                   help="also flag people approaching so fast that they arrive within S seconds")
    r.add_argument("--no-track", action="store_true", help="measure each frame alone: no track ids, no smoothing")
    r.add_argument("--no-draw", action="store_true", help="with --out: write people.jsonl only, no pictures")
    r.add_argument("--profile", action="store_true", help="print the median time of each stage at the end")
    r.add_argument("--max-frames", type=int, help="stop after this many frames")
    r.add_argument("--bag", type=Path, metavar="PATH",
                   help="also write a ROS 2 bag: PATH.mcap (one MCAP file) or a folder (sqlite3) with "
                        "image, depth, person mask, camera info and hdes_msgs/PersonArray (docs/ROS.md)")
    r.add_argument("--rerun", type=Path, metavar="FILE.rrd",
                   help="also record image, depth, people in 3D and distances for `rerun FILE.rrd` "
                        "(pip install 'hdes[rerun]')")
    r.set_defaults(handler=_run)

    s = commands.add_parser(
        "serve", help="a web page and a JSON API: upload an image or a video, or use the webcam",
        description="Serve the model on a web page (annotated frame, colourised depth, each person's distance, "
                    "FPS and latency) and a JSON API: POST /predict, GET /health, WebSocket /ws. "
                    "API docs at /docs. Needs pip install 'hdes[serve]'.")
    _add_predictor_arguments(s)
    s.add_argument("--host", default="127.0.0.1", help="address to listen on (default: %(default)s, this "
                                                       "machine only; 0.0.0.0 for the network)")
    s.add_argument("--port", type=int, default=8000, help="default: %(default)s")
    s.add_argument("--warn-distance", type=float, metavar="M", help="flag people nearer than M metres")
    s.add_argument("--max-upload-mb", type=float, default=20.0, help="larger uploads are refused "
                                                                     "(default: %(default)s)")
    s.set_defaults(handler=_serve)

    d = commands.add_parser("demo", help="the offline demo: a synthetic clip through `hdes run`",
                            description="Render a short synthetic clip of people walking toward and past the "
                                        "camera, run the pipeline with the shipped weights, and score each "
                                        "person's distance against the clip's exact ground truth.")
    d.add_argument("--out", type=Path, default=Path("demo_out"), help="default: %(default)s")
    d.add_argument("--frames", type=int, default=60, help="clip length at 10 frames/s (default: %(default)s)")
    d.add_argument("--model", help=_model_help("another model file"))
    d.add_argument("--backend", choices=["torch", "onnxruntime", "openvino"], help="default: torch")
    d.set_defaults(handler=_demo)


def _add_deploy_commands(commands) -> None:
    ex = commands.add_parser("export", help="export a checkpoint to ONNX, OpenVINO or TensorRT (fp32/fp16/bf16/int8)",
                             description="ONNX (opset 18, input 'image', outputs 'depth' and 'seg', hdes metadata), "
                                         "OpenVINO IR, or a TensorRT engine. INT8 is static post-training "
                                         "quantization (QDQ, per-channel 7-bit weights, so that CPUs without VNNI do not saturate) "
                                         "calibrated on --calib frames.")
    ex.add_argument("--ckpt", type=Path, required=True, help="checkpoint, or a run folder (its best.pt)")
    ex.add_argument("--format", required=True, choices=["onnx", "openvino", "tensorrt"])
    ex.add_argument("--precision", default="fp32", choices=["fp32", "fp16", "bf16", "int8"],
                    help="default: %(default)s")
    ex.add_argument("--calib", type=Path, help="calibration frames for int8: an hdes dataset or an image folder")
    ex.add_argument("--calib-frames", type=int, default=64, help="default: %(default)s")
    ex.add_argument("--size", metavar="HxW", help="fixed input size (default: the run's training size)")
    ex.add_argument("--dynamic", action="store_true", help="dynamic batch, height and width")
    ex.add_argument("--out", type=Path, required=True, help="file to write (.onnx, .xml or .engine)")
    ex.set_defaults(handler=_export)

    bench = commands.add_parser("bench", help="benchmarks")
    bench_sub = bench.add_subparsers(dest="bench_command", metavar="COMMAND", required=True)
    speed = bench_sub.add_parser(
        "speed", help="batch-1 latency and FPS of models on backends",
        description="Exports each model (random weights) per size, then times every (model, backend, size) "
                    "in interleaved blocks so that ratios measured in one run hold. Prints the paper's "
                    "Tables 4, 5 and 7 layouts.")
    speed.add_argument("--models", help="comma-separated registry names or variants (default: hdesnet,fastdepth)")
    speed.add_argument("--paper-tables", action="store_true", help="add every model of the paper's Tables 4, 5, 7")
    speed.add_argument("--backends", default="torch,onnxruntime,openvino",
                       help="comma-separated: torch, onnxruntime[-int8], openvino[-bf16|-int8], tensorrt[-int8] "
                            "(default: %(default)s)")
    speed.add_argument("--sizes", default="240x320", help="HxW, comma-separated (default: %(default)s)")
    speed.add_argument("--threads", type=int, default=2, help="default: %(default)s")
    speed.add_argument("--device", default="cpu", help="device of the torch backend: cpu or cuda (default: "
                                                       "%(default)s)")
    speed.add_argument("--rounds", type=int, default=5, help="interleaved rounds (default: %(default)s)")
    speed.add_argument("--block-s", type=float, default=0.3, help="seconds per block (default: %(default)s)")
    speed.add_argument("--json", type=Path, help="write the raw results")
    speed.add_argument("--markdown", type=Path, help="write the tables")
    speed.set_defaults(handler=_bench_speed)


def _add_model_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--model", default="hdesnet", help="registered model (see `hdes models`; default: "
                                                           "%(default)s)")
    parser.add_argument("--num-classes", type=int, help="segmentation classes (default: 2, background + person)")
    parser.add_argument("--aspp", choices=["optimized", "original", "released", "none"], help="HDES-Net ASPP preset")
    parser.add_argument("--backbone", help="HDES-Net backbone: mobilenet_v1, mobilenet_v2, resnet18, resnet50, vgg16")
    parser.add_argument("--output-stride", type=int, choices=[16, 32], help="HDES-Net encoder stride")
    parser.add_argument("--width-mult", type=float, help="MobileNet width multiplier")
    parser.add_argument("--no-fuse", action="store_true", help="HDES-Net without semantic-to-depth fusion")
    parser.add_argument("--model-option", "-o", action="append", metavar="KEY=VALUE",
                        help="any other model option, repeatable")


def _add_train_commands(commands) -> None:
    from .engine.config import RECIPES, Recipe, TrainConfig

    tr = commands.add_parser(
        "train", help="train a model with the paper's recipes",
        description="Train a model on an hdes dataset. Checkpoints (RUN/last.pt every --ckpt-every-steps "
                    "and every epoch, RUN/best.pt by --val-metric) are written atomically; --resume RUN "
                    "continues a killed run exactly where it stopped, and --resume WEIGHTS continues it at the "
                    "step of its fp32 weights on a machine without RUN. Under torchrun it trains with DDP.",
        epilog="recipes: " + "; ".join(f"{k}: {r.optimizer} lr {r.lr:g}, wd {r.weight_decay:g}, {r.schedule} "
                                       f"schedule, {r.epochs} epochs, batch {r.batch_size}"
                                       for k, r in RECIPES.items()))
    _add_model_arguments(tr)
    help_of = {f.name: f.metadata["help"] for f in fields(TrainConfig)}
    tr.add_argument("--data", type=Path, help=help_of["data"])
    tr.add_argument("--mix-data", type=Path, nargs="+", default=[], metavar="DIR", help=help_of["mix_data"])
    tr.add_argument("--out", type=Path, help=help_of["out"])
    tr.add_argument("--resume", type=Path, metavar="RUN|WEIGHTS",
                    help="continue the run in RUN (its saved config is used), or the run that the fp32 weights "
                         "WEIGHTS (scripts/publish_weights.py) were written from, at their step, with the "
                         "optimiser's moments started again, in --out or the run's own folder")
    tr.add_argument("--init", type=Path, metavar="CKPT", help="start from a checkpoint's weights")
    tr.add_argument("--recipe", default="quick", choices=list(RECIPES), help="default: %(default)s")
    _add_config_flags(tr, Recipe, overrides=True)
    _add_config_flags(tr, TrainConfig)
    tr.add_argument("--max-steps", type=int, help="stop after this many steps in total (checkpointed)")
    tr.set_defaults(handler=_train)

    ev = commands.add_parser("eval", help="evaluate a checkpoint with the paper's metrics",
                             description="RMSE, δ1 and People IoU as the paper defines them, plus MAE, AbsRel, "
                                         "δ2, δ3, mIoU, errors on person pixels and per-person distance errors.")
    ev.add_argument("--ckpt", type=Path, required=True, help="a checkpoint, or a run folder (its best.pt)")
    ev.add_argument("--data", type=Path, required=True)
    ev.add_argument("--split", default="test", help="train, test or all (default: %(default)s)")
    ev.add_argument("--json", type=Path, help="also write the metrics as JSON")
    ev.add_argument("--figures", type=Path, help="write qualitative panels (like the paper's Fig. 5) here")
    ev.add_argument("--batch-size", type=int, default=8)
    ev.add_argument("--workers", type=int, default=2)
    ev.add_argument("--device", default="auto")
    ev.add_argument("--resize", metavar="HxW", help="resize frames (default: the run's training size)")
    _add_flip_average_argument(ev)
    ev.set_defaults(handler=_eval)


def _add_data_commands(commands) -> None:
    from .data.synth.presets import BODY_HEIGHTS, PRESETS, SCENARIOS

    data = commands.add_parser("data", help="make, import, check and look at datasets",
                               description="Datasets in the hdes format (docs/DATASETS.md).")
    sub = data.add_subparsers(dest="data_command", metavar="COMMAND", required=True)

    synth = sub.add_parser("synth", help="render a synthetic RGB-D people dataset",
                           description="Render indoor scenes with posed people (anny bodies, Embree ray "
                                       "casting). Reruns skip finished frames; the same seed gives "
                                       "bit-identical frames whatever the worker count.")
    synth.add_argument("--out", type=Path, required=True, help="dataset folder to create or extend")
    synth.add_argument("--preset", default="cad60", choices=sorted(PRESETS),
                       help="camera, scenes and people like the paper's dataset (default: %(default)s)")
    synth.add_argument("--frames", type=int, default=200, help="frames to render (default: %(default)s)")
    synth.add_argument("--start", type=int, default=0, help="first frame index, to split work across "
                                                            "machines (default: %(default)s)")
    synth.add_argument("--seed", type=int, default=0, help="random seed (default: %(default)s)")
    synth.add_argument("--workers", type=int, default=1, help="rendering processes (default: %(default)s)")
    synth.add_argument("--width", type=int, help="image width in pixels (default: the preset's)")
    synth.add_argument("--height", type=int, help="image height in pixels (default: the preset's)")
    synth.add_argument("--min-people", type=int, help="people per sequence, at least (default: the preset's)")
    synth.add_argument("--max-people", type=int, help="people per sequence, at most (default: the preset's)")
    synth.add_argument("--sequence-length", type=int, help="frames per sequence (default: the preset's, 20)")
    synth.add_argument("--clean-depth", action="store_true", help="exact depth: no sensor noise or dropouts")
    synth.add_argument("--randomize", action="store_true",
                       help="domain randomisation for training: varied rooms, clutter, posters and windows, "
                            "tinted lights, camera 0.3-2.5 m high with 45-100 deg field of view, 1-4 people "
                            "from 0.4 m, cut by the border, crouching and lying, camera effects")
    synth.add_argument("--scenario", default="random", choices=list(SCENARIOS),
                       help="random, or approach: one person walks up to the camera, another crosses")
    synth.add_argument("--person-distance", type=float, nargs=2, metavar=("MIN", "MAX"),
                       help="people's distance from the camera in metres, from 0.35 (default: the preset's; "
                            "cad60 1.0-4.5). Near ranges put people cut by the bottom edge in view")
    synth.add_argument("--body-heights", default="uniform", choices=BODY_HEIGHTS,
                       help="who: adults aged 18-77 with heights by age and sex as anny's WHO-calibrated "
                            "distribution has them (men 1.74 +- 0.08 m, women 1.63 +- 0.09 m); uniform (default, "
                            "the sets rendered before sitting 22): anny's dials uniform, adults 1.79 +- 0.23 m")
    synth.add_argument("--split-by", default="sequence", choices=["sequence", "frame"],
                       help="9:1 train/test split unit (default: %(default)s, leak-free)")
    synth.set_defaults(handler=_data_synth)

    check = sub.add_parser("check", help="validate a dataset and print its statistics")
    check.add_argument("dir", type=Path)
    check.set_defaults(handler=_data_check)

    show = sub.add_parser("show", help="draw a contact sheet of RGB | depth | mask")
    show.add_argument("dir", type=Path)
    show.add_argument("--n", type=int, default=16, help="frames on the sheet (default: %(default)s)")
    show.add_argument("--columns", type=int, default=2, help="frames per row (default: %(default)s)")
    show.add_argument("--out", type=Path, default=Path("sheet.png"), help="PNG to write (default: %(default)s)")
    show.set_defaults(handler=_data_show)

    imp = sub.add_parser("import", help="convert CAD-60, CAD-120, EPFL RGB-D or the authors' prepared layout",
                         description="Read a raw dataset's own layout, pair RGB and depth, convert depth to "
                                     "millimetre PNGs and write the hdes format. Person masks start as 'ignore' "
                                     "(255) unless the layout has labels; fill them with `hdes data label`.")
    imp.add_argument("dataset", choices=["cad60", "cad120", "epfl", "released"])
    imp.add_argument("raw", type=Path, help="the raw dataset folder")
    imp.add_argument("--out", type=Path, required=True, help="dataset folder to write")
    imp.add_argument("--depth-scale", type=float, help="millimetres per raw depth unit (default: cad60 1, "
                                                       "cad120 0.1, epfl 1)")
    imp.add_argument("--intrinsics", help="fx,fy,cx,cy in pixels (default: the dataset's Kinect)")
    imp.add_argument("--person-label", type=int, default=1, help="person id in released label maps "
                                                                 "(default: %(default)s)")
    imp.add_argument("--split-by", default="sequence", choices=["sequence", "frame"],
                     help="9:1 train/test split unit (default: %(default)s)")
    imp.add_argument("--seed", type=int, default=0, help="split seed (default: %(default)s)")
    imp.set_defaults(handler=_data_import)

    label = sub.add_parser("label", help="person masks from Mask R-CNN (COCO), as the paper made them")
    label.add_argument("dir", type=Path)
    label.add_argument("--weights", type=Path, help="torchvision maskrcnn_resnet50_fpn COCO weights (default: the "
                                                    "torch hub cache)")
    label.add_argument("--score-threshold", type=float, default=0.5, help="default: %(default)s")
    label.add_argument("--mask-threshold", type=float, default=0.5, help="default: %(default)s")
    label.add_argument("--min-size", type=int, default=800, help="Mask R-CNN input size (default: %(default)s)")
    label.add_argument("--device", default="cpu", help="torch device (default: %(default)s)")
    label.set_defaults(handler=_data_label)


#: what a user's input can raise; main() prints it as one line (HDES_DEBUG=1: the traceback)
USER_ERRORS = (ValueError, TypeError, OSError, FloatingPointError, ImportError, RuntimeError)
#: options whose value may start with '-' (argparse would take `--intrinsics -259,...` for an option)
NEGATIVE_VALUE_OPTIONS = ("--intrinsics",)
MAX_MESSAGE_CHARS = 400
#: the commands whose --out is a folder (the others write one file)
FOLDER_OUTPUTS = ("data synth", "data import", "train", "run", "demo")


def _join_negative_values(argv: list[str]) -> list[str]:
    """`--intrinsics -259,259,160,120` -> `--intrinsics=-259,259,160,120`."""
    joined, tokens = [], iter(argv)
    for token in tokens:
        if token in NEGATIVE_VALUE_OPTIONS:
            value = next(tokens, None)
            joined.append(token if value is None else f"{token}={value}")
        else:
            joined.append(token)
    return joined


def _one_line(error: BaseException) -> str:
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    text = lines[0] if lines else type(error).__name__
    return text if len(text) <= MAX_MESSAGE_CHARS else text[:MAX_MESSAGE_CHARS - 3] + "..."


def _interrupted(name: str, args: argparse.Namespace) -> str:
    if name == "train":
        run = args.resume or args.out
        return f"interrupted; its last checkpoint is kept: continue with `hdes train --resume {run}`"
    if name in ("data synth", "data import", "data label"):
        return "interrupted; finished frames are kept: rerun the same command to continue"
    return "interrupted"


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(_join_negative_values(sys.argv[1:] if argv is None else list(argv)))
    name = " ".join(filter(None, [args.command, getattr(args, "data_command", None),
                                  getattr(args, "bench_command", None)]))
    try:
        if getattr(args, "out", None) is not None:  # every command's --out: refused before any work
            check_writable(args.out, "--out", folder_wanted=name in FOLDER_OUTPUTS)
        return args.handler(args)
    except USER_ERRORS as error:
        if os.environ.get("HDES_DEBUG"):
            raise
        print(f"hdes {name}: error: {_one_line(error)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"hdes {name}: {_interrupted(name, args)}", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
