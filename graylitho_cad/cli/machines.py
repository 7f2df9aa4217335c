"""The ``graylitho machines`` command: the bundled machine profiles, or one profile's values with
their sources.

``register`` adds the subcommand to an argparse ``subparsers`` object; its handler returns the exit
status and raises a :class:`~graylitho_cad.errors.GrayLithoError` for bad input.
"""

from __future__ import annotations

import argparse


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``graylitho machines [NAME]``."""
    p = subparsers.add_parser(
        "machines", help="the machine profiles: frame, pixel, levels, formats, with sources",
        description="List the bundled machine profiles, or show one (a bundled name or a "
                    "profile .yaml) with every value and where it comes from. A template has "
                    "blanks to fill in before rendering for it.")
    p.add_argument("name", nargs="?", metavar="NAME|PROFILE.yaml", help="profile to show")
    p.set_defaults(func=machines_command)
    return p


def machines_command(args: argparse.Namespace) -> int:
    """Handler of ``graylitho machines``."""
    from pathlib import Path

    from ..machines.profile import known_machines, load_machine

    if not args.name:
        for name in known_machines():
            profile = load_machine(name)
            frame = f"{profile.frame[0]} x {profile.frame[1]} px" if profile.frame else "-"
            pixel = f"{profile.pixel:g} µm ({profile.objective})" if profile.pixel else "-"
            state = "template, to fill in" if profile.is_template else profile.kind
            print(f"{name:30s} {frame:18s} {pixel:18s} {state}: {profile.description}")
        return 0
    profile = load_machine(args.name, base_dir=Path.cwd(), where="machines")
    print(f"{profile.name}: {profile.description} ({profile.kind})")
    for key, entry in profile.describe().items():
        if key in ("name", "description", "kind", "file", "blanks", "objective"):
            continue
        if key == "objectives":
            for objective, value in entry.items():
                used = " (in use)" if objective == profile.objective else ""
                print(f"  objective {objective}{used}: {value['pixel_um']:g} µm per pixel  "
                      f"[{value['source']}]")
            continue
        print(f"  {key}: {entry['value']}  [{entry['source']}]")
    if profile.blanks:
        print(f"  template: fill in {', '.join(profile.blanks)} before rendering for it")
    left_out = [k for k in ("frame", "bits", "gray_range", "response", "formats", "mirror",
                            "irradiance", "time", "psf")
                if k not in profile.values and k not in profile.blanks]
    if left_out:
        print(f"  not stated (left out, not guessed): {', '.join(left_out)}")
    return 0
