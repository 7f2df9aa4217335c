"""Fuzzing in the normal test run: generated recipes, sweeps, contrast-curve CSVs and fitted
calibrations, each answered by success or by exit status 2 with exactly one line on stderr, in
bounded time. Derandomized, so every run tries the same cases."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from graylitho_cad.cli import main

#: Seconds one generated case may take.
CASE_SECONDS = 20.0
CALIBRATIONS = Path(__file__).resolve().parents[1] / "calibrations"

#: Each example gets a fresh ``capsys`` read and writes over the same outputs.
HEALTH = [HealthCheck.function_scoped_fixture, HealthCheck.too_slow, HealthCheck.data_too_large]


@pytest.fixture
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


def answered(capsys, argv: list[str]) -> tuple[int, str]:
    """Run the CLI in-process; check it answered with success or one line and exit 2."""
    capsys.readouterr()
    start = time.perf_counter()
    status = main(argv)
    elapsed = time.perf_counter() - start
    err = capsys.readouterr().err
    assert elapsed < CASE_SECONDS, f"{argv} took {elapsed:.1f} s"
    if status == 0:
        assert all(line.startswith("graylitho: warning: ") for line in err.splitlines()), err
    else:
        assert status == 2, (status, err)
        assert err.count("\n") == 1 and err.endswith("\n"), err
        assert err.startswith("graylitho: error: ") and len(err) < 1000, err
    return status, err


def render(capsys, folder: Path, text: str | bytes, *extra: str) -> tuple[int, str]:
    recipe = folder / "recipe.yaml"
    recipe.write_bytes(text if isinstance(text, bytes) else text.encode("utf-8", "surrogatepass"))
    return answered(capsys, ["render", str(recipe), "-o", str(folder / "mask.tif"), "-q",
                             "--force", *extra])


# ----------------------------------------------------------------------------- recipe text

SEEDS = [
    """canvas: {size: [20, 10], pixel: 1}
max_depth: 15
shapes:
  - {type: cone, at: [5, 5], radius: 3, height: 5}
  - {type: cube, at: [14, 5], size: [4, 4, 2], rotate: 30}
""",
    """canvas: {size: [20, 10], pixel: 1}
max_depth: 10
polarity: mold
antialias: 2
shapes:
  - type: lens_array
    at: [10, 5]
    lens: {diameter: 3, sag: 1}
    pitch: [4, 4]
    count: [3, 2]
    packing: hex
""",
    """canvas: {size: [20, 10], pixel: 1}
max_depth: 12
tone: negative
mirror: x
shapes:
  - type: difference
    at: [10, 5]
    base: {type: cube, size: [12, 8, 6]}
    minus:
      - {type: cylinder, radius: 2, height: 8}
  - {type: stairs, at: [4, 5], size: [6, 4], steps: 3, height: 4}
""",
    """canvas: {size: [20, 10], pixel: 1}
max_depth: 8
levels: 16
shapes:
  - {type: sinusoid, at: [10, 5], size: [18, 8], period: [6, null], amplitude: 2}
  - &p {type: pyramid, at: [3, 3], base: 2, height: 3}
  - {type: union, shapes: [{type: hemisphere, at: [15, 5], radius: 2}, {type: ramp, at: [2, 7], size: [3, 2], height: 1}]}
""",
]

#: Text inserted by mutations: YAML syntax, control bytes, numbers PyYAML 1.1 misreads.
PIECES = [":", "[", "]", "{", "}", ", ", "- ", "\n", "  ", "&a ", "*a", "!!set ", "!!python/name:os.system ",
          "? ", "#", "'", '"', "\x00", "\x07", "\t", "015", "08", "1:30", "1e30", "-1", "0", "1e-300",
          "9" * 400, "9" * 4400, "9223372036854775808", ".nan", ".inf", "null", "true", "µm",
          "250 nm", "x" * 300, "type: union", "shapes: [", "levels: []", "count: 1000000000"]


@st.composite
def mutated_recipe(draw) -> str:
    text = draw(st.sampled_from(SEEDS))
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["insert", "delete", "replace", "line", "number"]))
        at = draw(st.integers(0, len(text)))
        if kind == "insert":
            text = text[:at] + draw(st.sampled_from(PIECES)) + text[at:]
        elif kind == "delete":
            text = text[:at] + text[at + draw(st.integers(1, 8)):]
        elif kind == "replace":
            text = text[:at] + draw(st.text(min_size=1, max_size=3)) + text[at + 1:]
        elif kind == "line":
            lines = text.split("\n")
            i, j = draw(st.integers(0, len(lines) - 1)), draw(st.integers(0, len(lines) - 1))
            lines.insert(j, lines[i])
            text = "\n".join(lines)
        else:
            digits = [k for k, c in enumerate(text) if c.isdigit()]
            if digits:
                k = draw(st.sampled_from(digits))
                text = text[:k] + draw(st.sampled_from(PIECES[20:33])) + text[k + 1:]
    return text


@settings(derandomize=True, max_examples=700, deadline=None, database=None,
          suppress_health_check=HEALTH)
@given(text=mutated_recipe())
def test_mutated_recipe_text(capsys, folder, text):
    render(capsys, folder, text)


# --------------------------------------------------------------------- structured recipes



def mostly(good, bad, odds: int = 12):
    """``good`` values, and one time in ``odds`` a ``bad`` one."""
    return st.integers(0, odds - 1).flatmap(lambda k: bad if k == 0 else good)


LENGTH = mostly(st.one_of(st.floats(0.5, 8).map(lambda v: round(v, 3)), st.integers(1, 6),
                          st.sampled_from(["2 um", "500 nm", "0.003 mm"])),
                st.sampled_from([0, -2, 1e-9, 1e-4, 1e30, -1e30, "3 furlongs", "1:30",
                                 float("nan"), float("inf"), True, None, [], {}, "x" * 200,
                                 2 ** 63, 10 ** 400, 20000]))
COUNT = mostly(st.integers(1, 4), st.sampled_from([0, -1, 2 ** 31, 2 ** 63, 10 ** 10, 1.5, "3"]))
PAIR = mostly(st.lists(LENGTH, min_size=2, max_size=2),
              st.one_of(st.lists(LENGTH, max_size=3), LENGTH,
                        st.fixed_dictionaries({"x": LENGTH, "y": LENGTH})), odds=8)
AT = mostly(st.tuples(st.floats(0, 20), st.floats(0, 10)).map(lambda p: [round(v, 2) for v in p]),
            st.one_of(PAIR, st.tuples(st.floats(-50, 70), st.floats(-50, 60)).map(list)), odds=8)


def solid(draw_type=None):
    kinds = {
        "cone": {"radius": LENGTH, "height": LENGTH, "top_radius": LENGTH},
        "cylinder": {"radius": LENGTH, "height": LENGTH},
        "cube": {"size": st.one_of(LENGTH, st.lists(LENGTH, min_size=3, max_size=3))},
        "pyramid": {"base": LENGTH, "height": LENGTH, "top": LENGTH},
        "hemisphere": {"radius": LENGTH},
        "lens": {"diameter": LENGTH, "sag": mostly(st.floats(0.1, 0.25), LENGTH)},
        "ramp": {"size": PAIR, "height": LENGTH},
        "stairs": {"size": PAIR, "steps": COUNT, "height": LENGTH,
                   "levels": st.lists(LENGTH, max_size=4)},
        "sinusoid": {"size": PAIR, "period": st.lists(st.one_of(LENGTH, st.none()), min_size=2,
                                                      max_size=2), "amplitude": LENGTH,
                     "offset": LENGTH},
        "nonesuch": {"radius": LENGTH},
    }

    @st.composite
    def make(draw):
        kind = draw(mostly(st.sampled_from(sorted(set(kinds) - {"nonesuch"})),
                           st.just("nonesuch")))
        params = kinds[kind]
        required = {"cone": ["radius", "height"], "cylinder": ["radius", "height"],
                    "pyramid": ["base", "height"], "lens": ["diameter", "sag"],
                    "ramp": ["size", "height"], "stairs": ["size", "steps", "height"],
                    "sinusoid": ["size", "period", "amplitude"]}
        keys = sorted(params)
        chosen = required.get(kind, keys[:1])
        if draw(st.integers(0, 3)) == 0:
            chosen = draw(st.lists(st.sampled_from(keys), unique=True))
        shape = {"type": kind, "at": draw(AT)}
        for key in chosen:
            shape[key] = draw(params[key])
        if draw(st.booleans()):
            shape["rotate"] = draw(st.one_of(st.floats(-720, 720), st.sampled_from(
                [float("nan"), "30", 1e300])))
        if draw(st.integers(0, 5)) == 0:
            shape["z"] = draw(LENGTH)
        return shape

    return make()


def composite(inner):
    return st.one_of(
        st.fixed_dictionaries({"type": st.just("array"), "at": AT, "of": inner, "pitch": PAIR,
                               "count": st.one_of(COUNT, st.lists(COUNT, max_size=3))}),
        st.fixed_dictionaries({"type": st.just("lens_array"), "at": AT,
                               "lens": st.fixed_dictionaries({"diameter": LENGTH, "sag": mostly(
                                   st.floats(0.1, 0.25), LENGTH)}),
                               "pitch": PAIR, "count": COUNT}),
        st.fixed_dictionaries({"type": st.sampled_from(["union", "intersection"]), "at": AT,
                               "shapes": mostly(st.lists(inner, min_size=1, max_size=3),
                                                st.just([]))}),
        st.fixed_dictionaries({"type": st.just("difference"), "at": AT, "base": inner,
                               "minus": mostly(st.lists(inner, min_size=1, max_size=2),
                                               st.just([]))}),
    )


SHAPE = st.recursive(solid(), composite, max_leaves=4)
SETTINGS = {
    "max_depth": mostly(st.floats(6, 25).map(lambda v: round(v, 2)),
                        st.sampled_from([0, -1, "15 um", 1e30, "015"])),
    "polarity": mostly(st.sampled_from(["resist", "mold"]), st.just("both")),
    "tone": mostly(st.sampled_from(["positive", "negative"]), st.just(1)),
    "mirror": mostly(st.sampled_from(["none", "x", "y"]), st.just("z")),
    "antialias": mostly(st.integers(1, 3), st.sampled_from([0, 16, 17, 1.5])),
    "calibration": mostly(st.sampled_from(["linear", "illustrative-thick-positive"]),
                          st.sampled_from(["nosuch", "missing.yaml", "missing.csv"])),
    "levels": mostly(st.one_of(st.none(), st.integers(2, 300)), st.integers(-1, 1)),
    "clip": st.booleans(),
    "dither": mostly(st.sampled_from(["none", "floyd-steinberg"]), st.just("bayer")),
    "bits": mostly(st.sampled_from([8, 16]), st.just(12)),
    "tolerance": mostly(st.sampled_from([0.005, 0.05, 0.02]), st.sampled_from([1e-7, 0, 1e3])),
}


@st.composite
def structured_recipe(draw) -> str:
    data = {"canvas": {"size": [20, 10], "pixel": 1}}
    if draw(st.integers(0, 9)) == 0:
        data["canvas"] = {"size": draw(PAIR), "pixel": draw(LENGTH)}
    for key in draw(st.lists(st.sampled_from(sorted(SETTINGS)), unique=True, max_size=3)):
        data[key] = draw(SETTINGS[key])
    data.setdefault("max_depth", 15)
    data["shapes"] = draw(mostly(st.lists(SHAPE, min_size=1, max_size=3), st.just([])))
    return json.dumps(data, allow_nan=True)  # JSON is YAML: the loader reads it as a recipe


@settings(derandomize=True, max_examples=700, deadline=None, database=None,
          suppress_health_check=HEALTH)
@given(text=structured_recipe())
def test_structured_random_recipes(capsys, folder, text):
    render(capsys, folder, text)


# ------------------------------------------------------------------------------------ sweeps

SWEEP = """canvas: {{size: [200, 100], pixel: 1}}
max_depth: 15
base: {base}
sweep:
  params:
    {axis}: {values}
{extra}layout: {layout}
"""


@st.composite
def sweep_text(draw) -> str:
    base, axis = draw(mostly(st.sampled_from([
        ("{type: cone, radius: 3, height: 5}", "radius"),
        ("{type: cone, radius: 3, height: 5}", "height"),
        ("{type: cube, size: [4, 4, 2]}", "size"),
        ("{type: lens_array, lens: {diameter: 3, sag: 1}, pitch: 4, count: 2}", "lens.sag"),
        ("{type: union, shapes: [{type: cone, radius: 2, height: 3}]}", "shapes[0].radius")]),
        st.tuples(st.sampled_from(["[]", "cone", "{type: cone}", "{type: cube, size: 2}"]),
                  st.sampled_from(["nonesuch", "type", "at", "", "radius"])), odds=6))
    values = draw(mostly(
        st.one_of(st.lists(st.floats(1, 4).map(lambda v: round(v, 2)), min_size=1, max_size=4,
                           unique=True).map(json.dumps),
                  st.sampled_from(["{start: 1, stop: 3, step: 0.5}", "[015, 08]"])),
        st.one_of(st.lists(LENGTH, max_size=5).map(json.dumps),
                  st.fixed_dictionaries({"start": LENGTH, "stop": LENGTH,
                                         "step": LENGTH}).map(json.dumps),
                  st.sampled_from(["[]", "3", "{start: 1, stop: 1000000, step: 1}", "[1:30]",
                                   "{start: 1, stop: 2, count: 3}"])), odds=5))
    extra = draw(mostly(st.sampled_from(["", "  polarity: [resist, mold]\n", "  combine: zip\n"]),
                        st.sampled_from(["  calibration: [linear, nosuch]\n",
                                         "  combine: cross\n"]), odds=5))
    layout = draw(mostly(st.sampled_from(["{cell: 20, gap: 5}", "{cell: auto, gap: 2}",
                                          "{cell: 20, gap: 5, labels: false}"]),
                         st.sampled_from(["{cell: 0}", "{cell: 1e9}", "{cell: [20, 20], "
                                          "columns: 0}", "{cell: 20, labels: {stroke: 1, "
                                          "depth: 99}}", "[]"]), odds=5))
    return SWEEP.format(base=base, axis=axis, values=values, extra=extra, layout=layout)


@settings(derandomize=True, max_examples=350, deadline=None, database=None,
          suppress_health_check=HEALTH)
@given(text=sweep_text())
def test_random_sweeps(capsys, folder, text):
    path = folder / "sweep.yaml"
    path.write_text(text, encoding="utf-8")
    answered(capsys, ["sweep", str(path), "-o", str(folder / "chip.tif"), "-q", "--force"])


# ----------------------------------------------------------------------- contrast-curve CSVs

NUMBER_TEXT = st.one_of(st.integers(-5, 300).map(str), st.floats(-2, 40).map(lambda v: f"{v:.3f}"),
                        st.sampled_from(["", "nan", "inf", "1e300", "-0", "x", "1,5", "0x10",
                                         "1e-300", "9" * 400, '"3"', " 4 "]))


@st.composite
def csv_text(draw) -> str:
    header = draw(mostly(st.sampled_from(["gray,depth_um", "gray,depth_um,std_um",
                                          "id,gray,x_um,y_um,size_um,depth_um,std_um,notes"]),
                         st.sampled_from(["depth_um,gray", "gray", "gray,depth",
                                          "gray,gray,depth_um", ""]), odds=5))
    columns = max(1, header.count(",") + 1)
    rows = []
    if draw(mostly(st.just(True), st.just(False), odds=5)):  # a plausible curve
        step = draw(st.integers(8, 30))
        for k, gray in enumerate(range(1, 200, step)):
            depth = max(0.0, (gray - 10) * 0.12)
            cells = [str(gray), f"{depth:.3f}", "0.2"][:columns]
            if header.startswith("id"):
                cells = [f"A{k}", str(gray), "0", "0", "10", f"{depth:.3f}", "0.2", ""]
            rows.append(",".join(cells))
    for _ in range(draw(mostly(st.just(0), st.integers(1, 4), odds=2))):
        rows.insert(draw(st.integers(0, len(rows))),
                    ",".join(draw(st.lists(NUMBER_TEXT, min_size=1, max_size=columns + 1))))
    return "\n".join([header, *rows]) + draw(st.sampled_from(["\n", "", "\n#c\n", "\x00"]))


@settings(derandomize=True, max_examples=250, deadline=None, database=None,
          suppress_health_check=HEALTH)
@given(text=csv_text(), model=mostly(st.sampled_from(["auto", "pchip", "poly", "hd", "sigmoid"]),
                                     st.just("spline")))
def test_random_calibration_csvs(capsys, folder, text, model):
    path = folder / "curve.csv"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    answered(capsys, ["calibrate", str(path), "-o", str(folder / "fit.yaml"), "--force",
                      "--model", model])


# ------------------------------------------------------------------------ fitted calibrations

FITTED = (CALIBRATIONS / "illustrative-thick-positive.yaml").read_text(encoding="utf-8")
FITTED_LINES = FITTED.splitlines()
VALUES = ["1e9", "1000000", "-1", "0", "[]", "{}", "null", "nan", ".inf", "1e300", "015", "x",
          "[1, 2]", "[0.0, 1e300, 2, 3, 4]", "[4, 3, 2, 1, 0]", "255", "65536", "1:30"]


@st.composite
def fitted_text(draw) -> str:
    lines = list(FITTED_LINES)
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(lines) - 1))
        line = lines[i]
        if ":" in line and draw(st.booleans()):
            key = line.split(":", 1)[0]
            lines[i] = f"{key}: {draw(st.sampled_from(VALUES))}"
        elif draw(st.booleans()):
            del lines[i]
        else:
            lines[i] = line[:draw(st.integers(0, len(line)))]
    return "\n".join(lines) + "\n"


@settings(derandomize=True, max_examples=300, deadline=None, database=None,
          suppress_health_check=HEALTH)
@given(text=fitted_text())
def test_random_fitted_calibrations(capsys, folder, text):
    (folder / "fit.yaml").write_text(text, encoding="utf-8")
    render(capsys, folder, "canvas: {size: [20, 10], pixel: 1}\nmax_depth: 20\n"
                           "calibration: fit.yaml\nclip: true\n"
                           "shapes:\n  - {type: cone, at: [10, 5], radius: 4, height: 20}\n")
