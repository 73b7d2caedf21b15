"""Frames per second of `hdes data synth` for each preset on this machine.

    python benchmarks/synth_speed.py [--frames 60] [--workers 2] [--json OUT]

Steady-state rate: renders N and then 2N new frames per preset and reports N divided by the
difference in time, so worker start-up and the body-model load cancel out. The body
model's one-time cache must already exist.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

from hdes.data.synth.generator import SynthConfig, generate
from hdes.data.synth.presets import PRESETS
from hdes.deploy.benchmark import cpu_name


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--presets", default=",".join(PRESETS))
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    results = {"cpu": cpu_name(), "cores": os.cpu_count(), "workers": args.workers, "presets": {}}
    for preset in args.presets.split(","):
        seconds = []
        for frames in (args.frames, 2 * args.frames):
            with tempfile.TemporaryDirectory() as tmp:
                start = time.perf_counter()
                generate(SynthConfig(preset=preset, frames=frames), Path(tmp), workers=args.workers, progress=False)
                seconds.append(time.perf_counter() - start)
        elapsed = seconds[1] - seconds[0]
        fps = args.frames / elapsed
        p = PRESETS[preset]
        results["presets"][preset] = {"resolution": f"{p.width}x{p.height}", "frames": args.frames,
                                      "seconds": round(elapsed, 2), "fps": round(fps, 2)}
        print(f"{preset:7s} {p.width}x{p.height}: {fps:5.2f} frames/s ({args.frames} frames, "
              f"{args.workers} workers, {results['cpu']})", flush=True)
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
