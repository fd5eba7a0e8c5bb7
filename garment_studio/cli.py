"""The ``garment-studio`` command line.

Every subcommand lives in ``garment_studio/commands/<name>.py`` with a ``HELP``
line, ``add_arguments(parser)`` and ``run(args) -> int``.  Heavy libraries
(torch, ezdxf, Qt) are imported inside the commands that need them, so the
CLI starts fast.  Errors about the user's input reach the terminal as one
line, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from garment_studio import __version__

COMMANDS = ("info", "template", "psg", "segment", "flatten", "export", "run", "train", "bench")


class UserError(Exception):
    """A problem with the user's input or environment, shown as one line."""


def _available_commands():
    for name in COMMANDS:
        try:
            yield name, importlib.import_module(f"garment_studio.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"garment_studio.commands.{name}":
                raise


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="garment-studio",
        description="From a draped 3D garment mesh to manufacturable 2D sewing patterns. "
        "With no command, opens the desktop app on the demo garment.",
    )
    parser.add_argument("--version", action="version", version=f"garment-studio {__version__}")
    parser.add_argument(
        "--screenshot", metavar="OUT.png", help="open the app, segment and flatten FILE, save a window image and exit"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module in _available_commands():
        command = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(command)
        command.set_defaults(_run=module.run)
    return parser


def _error_types():
    from garment_studio.mesh.errors import MeshError

    # OSError covers a missing file, no permission, a full or read-only disk.
    types = [UserError, MeshError, OSError]
    for module, name in (
        ("garment_studio.pattern.template", "TemplateError"),
        ("garment_studio.flatten.pattern_file", "PatternFileError"),
        ("garment_studio.segment.infer", "SegmentationError"),
        ("garment_studio.flatten.solver", "FlattenError"),
        ("garment_studio.segment.shipped", "ModelFileError"),
        ("garment_studio.export.piece", "ExportError"),
    ):
        try:
            types.append(getattr(importlib.import_module(module), name))
        except (ImportError, AttributeError):
            pass
    return tuple(types)


def _app_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="garment-studio", description="Open the desktop app.")
    parser.add_argument(
        "--screenshot", metavar="OUT.png", help="segment and flatten FILE, save a window image and exit"
    )
    parser.add_argument("file", nargs="?", help="mesh or project file to open (default: the demo garment)")
    return parser


def _looks_like_a_command(word: str) -> bool:
    """A bare word with no extension that is not a file: a mistyped subcommand, not a file for the app."""
    from pathlib import Path

    return word.isidentifier() and not Path(word).exists()


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    # No subcommand: open the app, optionally on a file.
    opens_app = not argv or (argv[0] not in COMMANDS and argv[0] not in ("-h", "--help", "--version"))
    if opens_app and argv and _looks_like_a_command(argv[0]):
        import difflib

        close = difflib.get_close_matches(argv[0], COMMANDS, n=1)
        hint = f"; did you mean '{close[0]}'?" if close else f"; commands are {', '.join(COMMANDS)}"
        print(f"garment-studio: error: unknown command '{argv[0]}'{hint}", file=sys.stderr)
        return 2
    parser = _app_parser() if opens_app else build_parser()
    args = parser.parse_args(argv)
    try:
        if not opens_app:
            if getattr(args, "_run", None) is None:
                parser.print_help()
                return 0
            return int(args._run(args) or 0)
        return _open_app(args)
    except KeyboardInterrupt:
        print("garment-studio: cancelled", file=sys.stderr)
        return 130
    except _error_types() as exc:
        if isinstance(exc, OSError) and exc.filename and str(exc.filename) not in str(exc):
            exc = f"{exc.filename}: {exc.strerror or exc}"
        print(f"garment-studio: error: {exc}", file=sys.stderr)
        return 1


def _open_app(args) -> int:
    try:
        app = importlib.import_module("garment_studio.app.main")
    except ModuleNotFoundError as exc:
        if not (exc.name or "").startswith("garment_studio.app"):
            raise
        build_parser().print_help()
        print("\nThe desktop app is not built yet; the commands above are available.")
        return 0
    return int(app.main(file=args.file, screenshot=args.screenshot) or 0)


if __name__ == "__main__":
    sys.exit(main())
