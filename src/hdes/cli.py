"""The `hdes` command line: `hdes <command> --help` for each command."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict

from tqdm import tqdm

from . import __version__


def _models_command(args: argparse.Namespace) -> int:
    from .models import VARIANTS, names
    from .models.summary import parse_size, summarize

    sizes = [parse_size(s) for s in args.sizes.split(",")]
    rows = [(name, name, {}) for name in names()]
    if args.variants:
        rows += [(variant, "hdesnet", options) for variant, options in VARIANTS.items() if options]
    summaries = [summarize(label, sizes, model_name, **options)
                 for label, model_name, options in tqdm(rows, desc="measuring models", disable=args.json)]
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
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.handler(args)
    except (ValueError, TypeError, FileNotFoundError) as error:
        print(f"hdes {args.command}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
