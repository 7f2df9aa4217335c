"""The ``graylitho schema`` command: the reference of every key, generated from the code.

    graylitho schema                      # the reference page (Markdown), as in docs/schema.md
    graylitho schema recipe|sweep|shapes|calibration|calibration-metadata|machine|psf
                                          # JSON Schema for editors
    graylitho schema -o docs/schema.md --force   # regenerate the committed page

``register`` adds the subcommand to an argparse ``subparsers`` object; its handler returns the exit
status and raises a :class:`~graylitho_cad.errors.GrayLithoError` for bad input.
"""

from __future__ import annotations

import argparse

SECTIONS = ("recipe", "sweep", "shapes", "calibration", "calibration-metadata",
            "machine", "psf")


def register(commands) -> argparse.ArgumentParser:
    schema = commands.add_parser(
        "schema", help="the reference of every recipe key, or a JSON Schema",
        description="Print the reference of every recipe, sweep, shape, calibration, chip "
                    "and machine-profile key (Markdown), or the JSON Schema of one kind of file "
                    "for editors.")
    schema.add_argument("section", nargs="?", choices=SECTIONS,
                        help="print this JSON Schema instead of the reference page")
    schema.add_argument("-o", "--output", metavar="FILE", help="write to FILE instead of stdout")
    schema.add_argument("--force", action="store_true", help="overwrite FILE")
    schema.set_defaults(func=schema_command)
    return schema


def schema_command(args: argparse.Namespace) -> int:
    text = json_schema_text(args.section) if args.section else reference_page()
    if args.output:
        from ..io.atomic import write_bytes

        write_bytes(args.output, text.encode("utf-8"), force=args.force)
    else:
        print(text, end="")
    return 0


def json_schema(section: str) -> dict:
    """The JSON Schema of ``section`` (one of :data:`SECTIONS`)."""
    from ..design import recipe_reference as schema
    from ..exposure.calibration.calibration_reference import calibration_schema, metadata_schema
    from ..exposure.psf.psf_reference import psf_schema, typed_psf
    from ..machines.profile_reference import machine_schema

    makers = {"recipe": schema.recipe_schema, "sweep": schema.sweep_schema,
              "shapes": schema.shapes_schema, "calibration": calibration_schema,
              "calibration-metadata": metadata_schema, "machine": machine_schema,
              "psf": psf_schema}
    made = makers[section]()
    return typed_psf(made) if section in ("recipe", "sweep") else made


def json_schema_text(section: str) -> str:
    import json

    return json.dumps(json_schema(section), indent=2, ensure_ascii=False) + "\n"


# ------------------------------------------------------------------------- the reference page


HEADER = """\
# graylitho-cad file reference

Generated from the code by `graylitho schema -o docs/schema.md --force`; a test compares this page
with the code, so it lists exactly the keys the loaders accept. For editors, `graylitho schema
recipe` (or `sweep`, `shapes`, `calibration`, `calibration-metadata`, `machine`, `psf`) prints a
JSON Schema.

Lengths are µm: a bare number is µm, and a string with a unit is accepted wherever a length is
(`"250 nm"`, `"12.5 um"`, `"12.5 µm"`, `"0.25 mm"`). An unknown key is an error that names the
file and line, with "did you mean" for a close spelling or a key of another section. *Default*
"required" means the key must be given; "none" means it is optional and unset by default.
"""


def _cell(value) -> str:
    text = str(value).replace("|", "\\|").replace("\n", " ")
    return text


def _default(value) -> str:
    from ..design.recipe_reference import REQUIRED

    if isinstance(value, str) and value == REQUIRED:
        return "required"
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f"`{value}`" if value else '`""`'
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_default(v).strip("`") for v in value) + "]"
    return str(value)


def table(keys, *, columns=("key", "type", "unit", "default", "bounds", "meaning")) -> str:
    """A Markdown table of :class:`~graylitho_cad.design.recipe_reference.Key` rows."""
    get = {"key": lambda k: f"`{k.path}`", "type": lambda k: k.type, "unit": lambda k: k.unit,
           "default": lambda k: _default(k.default), "bounds": lambda k: k.bounds,
           "meaning": lambda k: k.description}
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(_cell(get[c](k)) for c in columns) + " |" for k in keys]
    return "\n".join(lines) + "\n"


def reference_page() -> str:
    """The reference page: every key of every file the package reads, as Markdown."""
    from ..design import recipe_reference as schema
    from ..exposure.calibration import calibration_reference as calibration
    from ..exposure.psf.psf_reference import psf_key

    recipe = [psf_key(k) for k in schema.recipe_keys()]
    shared = {(k.path, k.type, repr(k.default)) for k in recipe}
    sweep = [k for k in map(psf_key, schema.sweep_keys())
             if (k.path, k.type, repr(k.default)) not in shared]
    parts = [HEADER,
             "\n## Render recipe (`graylitho render`)\n\n"
             "Top-level shapes are united; every shape is a mapping with a `type` "
             "(see Shapes).\n\n",
             table(recipe),
             "\n## Sweep recipe (`graylitho sweep`)\n\n"
             "Every key of a render recipe except `shapes`, with the same types and defaults "
             "(`polarity` and `calibration` are the values of cells that do not sweep them), "
             "and:\n\n",
             table(sweep),
             "\nA range, as a value of `sweep.params`, is a mapping of:\n\n",
             table(schema.range_keys()),
             "\n## Shapes\n\n"
             "Every shape takes `type` and the placement keys `at`, `rotate`, `z` besides its own "
             "parameters (`graylitho shapes NAME` shows one in full).\n\n",
             table(schema.placement_keys())]
    for section in schema.shape_sections():
        own = [k for k in section.keys if k.path not in ("at", "rotate", "z")]
        parts += [f"\n### `{section.name}` ({section.kind})\n\n{section.summary}\n\n", table(own)]
    parts += ["\n## Calibration files\n\n"
              "`calibration:` names `linear`, a file in a `calibrations/` folder, a fitted "
              "calibration YAML or a measured CSV.\n\n"
              "### Measured contrast curve (CSV)\n\n"
              "A header line of column names, then one row per gray level; lines starting "
              "with `#` are comments.\n\n",
              table(calibration.csv_keys()),
              "\n### Contrast-curve metadata (`NAME.meta.yaml` beside `NAME.csv`)\n\n",
              table(calibration.metadata_keys(), columns=("key", "type", "unit", "meaning")),
              "\n### Fitted calibration (YAML, written by `graylitho calibrate`)\n\n",
              table(calibration.fitted_keys(), columns=("key", "type", "default", "meaning")),
              "\n## Calibration chip (`graylitho chip`)\n\n"
              "Options (`--count`, `--levels`, ... on the command line; keyword arguments of "
              "`make_chip` in Python):\n\n",
              table(calibration.chip_keys()),
              "\nThe manifest CSV, one row per square:\n\n",
              table(calibration.manifest_keys(), columns=("key", "unit", "meaning"))]
    return "".join(parts) + psf_section() + machine_section() + wafer_section()


def psf_section() -> str:
    """The point-spread part of the reference page, from the models of each kind."""
    from ..exposure.psf.psf_reference import psf_keys
    from ..exposure.psf.spec import SPECS

    parts = ["\n## Point spread (`psf:` in a recipe or a machine profile, `--psf`)\n\n"
             "How the light of one pixel spreads in the resist: the text `gaussian SIGMA` "
             "(e.g. `\"gaussian 1.5 um\"`), or a mapping whose `kind` chooses one of the "
             "models below. The kernel is the PSF integrated over each pixel, normalised to "
             "sum 1.\n"]
    for kind in SPECS:
        parts += [f"\n### `kind: {kind}`\n\n", table(psf_keys(kind))]
    return "".join(parts)


def wafer_section() -> str:
    """The wafer-file part of the reference page."""
    from ..design.wafer import wafer_keys

    return "".join([
        "\n## Wafer files (`graylitho render WAFER.yaml -o WAFER.gds|.oas|.tif`)\n\n"
        "A YAML mapping with `wafer:` (and an optional `version: 1`): the die's recipe placed "
        "on every site whose die lies wholly within `diameter / 2 - exclusion` of the wafer's "
        "centre (the origin, µm), one AREF per row of sites; the sidecar lists each site "
        "(`row` from the top, `col` from the left, `x`, `y` of the die's centre) and "
        "`--preview` writes a wafer map. An image output is the die's mask once, with "
        "`WAFER.sites.csv` (`field,row,col,file,x,y`) for a machine that steps it.\n\n",
        table(wafer_keys())])


def machine_section() -> str:
    """The machine-profile part of the reference page."""
    from ..machines import profile_reference as machines

    return "".join([
        "\n## Machine profiles (`machine:` in a recipe, `graylitho machines`)\n\n"
        "A profile is a YAML mapping, bundled by name (the `machines/` folder) or given by "
        "path; every key is optional. Every measured value is an entry `{value: ..., source: "
        "\"...\"}`: the source says where the number comes from. A value nobody measured is "
        "left out, not guessed (`graylitho machines NAME` lists what is not stated).\n\n",
        table(machines.machine_keys()),
        "\nAn entry `{value, source}` is a mapping of:\n\n",
        table(machines.entry_keys(), columns=("key", "type", "default", "meaning")),
        "\nA *template* is a profile with blanks (a value given as `null`, `\"\"` or `[]`), "
        "such as the bundled `template-*` files: copy it, name it, and fill in each blank "
        "with its source, or delete what nobody states. A template is listed and shown, and "
        "refused for rendering while any blank is left.\n"])
