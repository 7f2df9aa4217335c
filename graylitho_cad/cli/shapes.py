"""The ``graylitho shapes`` command: the shape library with its parameters and units.

``register`` adds the subcommand to an argparse ``subparsers`` object; its handler returns the exit
status and raises a :class:`~graylitho_cad.errors.GrayLithoError` for bad input.
"""

from __future__ import annotations

import argparse


def register(commands) -> argparse.ArgumentParser:
    shapes = commands.add_parser("shapes", help="list the shape library",
                                 description="List the shapes and their parameters (µm).")
    shapes.add_argument("name", nargs="?", help="show one shape in full")
    shapes.set_defaults(func=shapes_command)
    return shapes


def shapes_command(args: argparse.Namespace) -> int:
    import inspect

    from ..library import REGISTRY, lookup

    if args.name:
        spec = lookup(args.name)
        print(f"{spec.name} ({spec.kind}): {spec.summary}")
        print("parameters (lengths in µm; strings such as '250 nm' or '0.25 mm' accepted):")
        rows = [*spec.parameters(), ("at", "[x, y] µm", (0, 0)), ("rotate", "degrees", 0),
                ("z", "length >= 0", 0)]
        width = max(len(kind) for _, kind, _ in rows)
        for name, kind, default in rows:
            shown = "required" if default == "required" else f"default {default!r}"
            print(f"  {name:12s} {kind:{width}s}  {shown}")
        doc = (inspect.getdoc(spec.build) or "").split("\n\n", 1)
        if len(doc) > 1:
            print()
            print("\n".join("  " + line if line else "" for line in doc[1].splitlines()))
        return 0
    print("shapes (every one also takes at: [x, y], rotate: deg, z; lengths in µm):")
    for name in sorted(REGISTRY):
        spec = REGISTRY[name]
        params = ", ".join(p if d == "required" else f"{p}={d!r}"
                           for p, _, d in spec.parameters())
        print(f"  {name:13s} {params}")
        print(f"  {'':13s} {spec.summary}")
    return 0
