"""Hostile-but-fair command lines: each bad input ends the command with status 2 and one line on stderr that
names the file, option, key or value and what would be right, before any work starts (no model is built,
no solver runs). The coarse-model cases are marked ``mystran``."""

import contextlib
import io
import time
from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

ALIAS_BOMB = ('history:\n  attitude_rad: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]\n'
              + "".join(f"x{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]\n" for i in range(1, 9)))

#: (file name, content, pieces the error line must name)
STUDY_FILES = [
    ("latin1.yaml", "name: caf\u00e9\nmodel: {preset: coarse}\n".encode("latin-1"),
     ["latin1.yaml", "not UTF-8", "byte offset 9", "UTF-8"]),
    ("utf16.yaml", "name: x\nmodel: {preset: coarse}\n".encode("utf-16"), ["utf16.yaml", "byte offset 0"]),
    ("empty.yaml", b"", ["empty.yaml", "empty study file", "model: {preset: coarse}"]),
    ("comments.yaml", b"# only a comment\n\n# and another\n", ["comments.yaml", "empty study file"]),
    ("nomodel.yaml", b"name: x\nhistory: {steps: 1}\n", ["nomodel.yaml", "model = None", "names its model"]),
    ("nullmodel.yaml", b"name: x\nmodel: null\n", ["nullmodel.yaml", "model = None"]),
    ("listmodel.yaml", b"name: x\nmodel: [coarse]\n", ["listmodel.yaml", "model = ['coarse']"]),
    ("dup.yaml", b"name: x\nmodel: {preset: coarse}\nhistory: {steps: 1}\nhistory: {steps: 2}\n",
     ["dup.yaml", "line 4", "key 'history' given twice", "first on line 3"]),
    ("nan.yaml", b"model: {preset: coarse}\nhistory: {amplitude_m: .nan}\n",
     ["nan.yaml", "history.amplitude_m = nan", "finite"]),
    ("nanstep.yaml", b"model: {preset: coarse}\nhistory: {step_s: .NaN}\n", ["nanstep.yaml", "history.step_s = nan"]),
    ("inf.yaml", b"model: {preset: coarse}\nhistory: {step_s: .inf}\n", ["inf.yaml", "history.step_s = inf"]),
    ("bomb.yaml", ALIAS_BOMB.encode(), ["bomb.yaml", "line 7", "expands to more than"]),
    ("brackets.yaml", b"[" * 50_000 + b"]" * 50_000, ["brackets.yaml", "nested deeper than"]),
    ("maps.yaml", b"a: " + b"{b: " * 5000 + b"1" + b"}" * 5000, ["maps.yaml", "nested deeper"]),
    ("blockmaps.yaml", "".join("  " * i + f"k{i}:\n" for i in range(500)).encode(), ["blockmaps.yaml", "line 64"]),
    ("huge.yaml", "".join("  " * i + f"k{i}:\n" for i in range(5000)).encode(),
     ["huge.yaml", "25028890 bytes, larger than the 16777216 bytes a study file may have"]),
    ("listvalue.yaml", b"model: {preset: coarse}\nhistory: {amplitude_m: [1, 2, 3]}\n",
     ["listvalue.yaml", "history.amplitude_m = [1, 2, 3]", "expected a number [m]"]),
]


@pytest.mark.parametrize(("name", "content", "needles"), STUDY_FILES, ids=[s[0] for s in STUDY_FILES])
def test_bad_study_files(tmp_path, cli, one_line, name, content, needles):
    path = tmp_path / name
    path.write_bytes(content)
    start = time.perf_counter()
    status, out, err = cli("run", path, "--out", tmp_path / "out", "--no-progress")
    assert status == 2 and out == ""
    one_line(err, "activemirror run: error:", *needles)
    assert time.perf_counter() - start < 10.0  # refused while read (the bomb once ran for minutes)
    assert not (tmp_path / "out").exists()  # nothing was built or written


def test_a_bad_study_fails_the_same_way_in_a_child_process(tmp_path, child, one_line):
    """The whole program, not only main(): one line, status 2, no traceback."""
    path = tmp_path / "latin1.yaml"
    path.write_bytes("name: caf\u00e9\n".encode("latin-1"))
    proc = child("run", path, "--out", tmp_path / "out")
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 2 and out == ""
    one_line(err, "latin1.yaml: not UTF-8 text")


def _sweep(tmp_path, parameters, **extra) -> Path:
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump({"name": "big", "study": {"model": {"preset": "coarse"}},
                                    "design": {"parameters": parameters, **extra}}))
    return path


def test_a_million_point_sweep_is_refused_before_expansion(tmp_path, cli, one_line):
    grid = {"controller.delay_fraction": [i / 100 for i in range(100)], "reduction.damping": [0.001] * 100,
            "history.seed": list(range(100))}
    start = time.perf_counter()
    status, _, err = cli("sweep", _sweep(tmp_path, grid), "--out", tmp_path / "out")
    assert status == 2 and time.perf_counter() - start < 5.0
    one_line(err, "sweep.yaml", "1000000 points", "100 × 100 × 100", "more than the 10000 allowed", "--max-points")
    status, _, err = cli("sweep", _sweep(tmp_path, {"history.seed": {"integers": [0, 9]}}, kind="random",
                                         samples=20_000, seed=1), "--out", tmp_path / "out")
    one_line(err, "20000 points", "samples")
    status, _, err = cli("sweep", _sweep(tmp_path, grid), "--out", tmp_path / "out", "--max-points", "0")
    one_line(err, "--max-points 0", ">= 1")


def test_sweep_limit_can_be_raised_and_counts_only(tmp_path):
    from activemirror.errors import ConfigError
    from activemirror.studies.sweep import design_size, load_sweep

    path = _sweep(tmp_path, {"controller.delay_fraction": [0.25, 0.5, 0.75], "reduction.damping": [0.002, 0.005]})
    assert design_size(yaml.safe_load(path.read_text())["design"]) == 6
    assert len(load_sweep(path).points) == 6
    with pytest.raises(ConfigError, match="has 6 points .* more than the 5 allowed"):
        load_sweep(path, max_points=5)


def test_bad_sweep_and_component_files(tmp_path, cli, one_line):
    sweep = tmp_path / "s.yaml"
    sweep.write_bytes("name: b\u00e4d\n".encode("latin-1"))
    status, _, err = cli("sweep", sweep, "--out", tmp_path / "out")
    assert status == 2
    one_line(err, "s.yaml: not UTF-8 text: byte 0xe4 at byte offset 7")
    nomodel = tmp_path / "nomodel.yaml"
    nomodel.write_text("name: x\nhistory: {steps: 1}\n")
    referring = tmp_path / "refers.yaml"
    referring.write_text("name: b\nstudy: nomodel.yaml\ndesign: {parameters: {history.seed: [1, 2]}}\n")
    one_line(cli("sweep", referring, "--out", tmp_path / "out")[2], "nomodel.yaml: model = None")
    components = tmp_path / "c.yaml"
    components.write_bytes("components:\n  m\u00e9:\n    pids: [1]\n".encode("utf-16"))
    deck = tmp_path / "deck.bdf"
    deck.write_text("BEGIN BULK\nENDDATA\n")
    status, _, err = cli("solve", deck, "--sol", "103", "--components", components, "--out", tmp_path / "o")
    assert status == 2
    one_line(err, "c.yaml: not UTF-8 text", "component file")


# ----------------------------------------------------------------------------------- output paths, counts
def _commands(tmp_path: Path, out: Path) -> dict:
    """Each command that writes into a folder, with ``out`` as that folder and inputs that need not exist
    (the folder is checked first)."""
    study, sweep, model = tmp_path / "s.yaml", tmp_path / "w.yaml", tmp_path / "model"
    return {"run": ["run", study, "--out", out], "model build": ["model", "build", "--preset", "coarse", "--out", out],
            "solve": ["solve", tmp_path / "d.bdf", "--sol", "103", "--out", out],
            "sweep": ["sweep", sweep, "--out", out], "identify": ["identify", model, "--out", out],
            "campaign": ["campaign", "--quick", "--out", out], "reduce": ["reduce", model, "--report", out],
            "tune-gains": ["tune-gains", study, "--out", out]}


@pytest.mark.parametrize("command", ["run", "model build", "solve", "sweep", "identify", "campaign", "reduce",
                                     "tune-gains"])
def test_output_folder_that_is_a_file_or_under_one(tmp_path, cli, one_line, command):
    afile = tmp_path / "afile"
    afile.write_text("not a folder")
    option = "--report" if command == "reduce" else "--out"
    status, _, err = cli(*_commands(tmp_path, afile)[command])
    assert status == 2
    one_line(err, f"{option} {afile}: exists and is not a folder")
    status, _, err = cli(*_commands(tmp_path, afile / "sub")[command])
    assert status == 2
    one_line(err, f"{option} {afile / 'sub'}: {afile} is a file")
    assert afile.read_text() == "not a folder"


def test_output_folder_not_writable(tmp_path, cli, one_line):
    """A folder on a read-only place (``/sys`` refuses new files even to root), and a mode-555 folder where the
    user is not root."""
    import os

    if Path("/sys").is_dir():
        status, _, err = cli(*_commands(tmp_path, Path("/sys/activemirror-out"))["run"])
        assert status == 2
        one_line(err, "--out /sys/activemirror-out", "not writable")
    if os.geteuid() != 0:
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o555)
        status, _, err = cli(*_commands(tmp_path, locked / "out")["sweep"])
        one_line(err, "not writable")


@pytest.mark.parametrize(("argv", "needles"), [
    (["solve", "d.bdf", "--sol", "103", "--n", "0", "--out", "o"], ["--n 0", "whole number >= 1"]),
    (["solve", "d.bdf", "--sol", "103", "--n", "-5", "--out", "o"], ["--n -5", ">= 1"]),
    (["modes", "x.op2", "--n", "-3"], ["--n -3", ">= 1"]),
    (["cache", "prune", "--max-gb", "nan"], ["--max-gb nan", "finite"]),
    (["cache", "prune", "--max-gb", "-1"], ["--max-gb -1.0", ">= 0"]),
    (["cache", "prune", "--older-than-days", "inf"], ["--older-than-days inf", "finite"]),
    (["sweep", "w.yaml", "--workers", "0", "--out", "o"], ["--workers 0", ">= 1"]),
    (["compare-plants", "--steps", "0", "--out", "o"], ["--steps 0"]),
    (["identify", "m", "--commands", "0", "--out", "o"], ["--commands 0"]),
    (["tune-gains", "s.yaml", "--samples", "-1", "--out", "o"], ["--samples -1"]),
    (["identify", "m", "--seed", "-1", "--out", "o"], ["--seed -1", ">= 0"]),
])
def test_counts_and_numbers_are_checked_up_front(tmp_path, monkeypatch, cli, one_line, argv, needles):
    monkeypatch.chdir(tmp_path)
    status, out, err = cli(*argv)
    assert status == 2 and out == ""
    one_line(err, *needles)
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_modes_n_takes_a_positive_count(validation_dir, cli):
    op2 = validation_dir / "sol_101_elements" / "mode_solid_shell_bar.op2"
    status, out, _ = cli("modes", op2, "--n", "2")
    assert status == 0 and len([line for line in out.splitlines() if line.strip()]) >= 2


# ------------------------------------------------------------------------------------------ solver inputs
def test_an_op2_given_as_the_deck(validation_dir, tmp_path, cli, one_line):
    op2 = validation_dir / "sol_101_elements" / "mode_solid_shell_bar.op2"
    status, _, err = cli("solve", op2, "--sol", "103", "--out", tmp_path / "o")
    assert status == 2
    one_line(err, f"{op2}: a binary file", "not a Nastran deck", ".bdf/.dat")


NO_MASS_DECK = """SOL 103
CEND
BEGIN BULK
GRID,1,,0.,0.,0.
GRID,2,,1.,0.,0.
GRID,3,,2.,0.,0.
CROD,1,1,1,2
CROD,2,1,2,3
PROD,1,1,1.e-4
MAT1,1,7.e10,,0.3
SPC1,1,123456,1
SPC1,1,23456,2,3
ENDDATA
"""


def test_a_deck_without_mass(tmp_path, cli, one_line):
    """Three CROD grids, MAT1 without RHO: no mass, so no modes; said before MYSTRAN runs (MYSTRAN itself
    reports 'TOO MANY EIGENVALUES REQUESTED … NEV=-1')."""
    deck = tmp_path / "nomass.bdf"
    deck.write_text(NO_MASS_DECK)
    status, _, err = cli("solve", deck, "--sol", "103", "--n", "2", "--out", tmp_path / "o")
    assert status == 2
    one_line(err, "nomass.bdf: the model has no mass", "density")
    assert not (tmp_path / "o").exists()
    with_rho = tmp_path / "rho.bdf"
    with_rho.write_text(NO_MASS_DECK.replace("MAT1,1,7.e10,,0.3", "MAT1,1,7.e10,,0.3,7800."))
    from activemirror.fem_import.solve import check_mass, read_bulk

    check_mass(read_bulk(with_rho), with_rho)  # density: mass, no error


def test_mystran_s_eigenvalue_message_is_explained():
    from activemirror.fem_import import mystran

    line = "m.ERR: *ERROR  9776: TOO MANY EIGENVALUES REQUESTED FOR THIS PROBLEM SIZE: NDOFL=3, NEV=-1."
    hints = [h for pattern, h in mystran._HINTS if pattern.search(line)]
    assert len(hints) == 1 and "no mass" in hints[0]
    hints = [h for pattern, h in mystran._HINTS if pattern.search(line.replace("NEV=-1", "NEV=12"))]
    assert len(hints) == 1 and "fewer modes" in hints[0]


# ----------------------------------------------------------------------------------- on the coarse model
@pytest.mark.mystran
def test_a_step_that_is_no_whole_number_of_samples_leaves_no_file(tmp_path, coarse_femodel, cli, one_line):
    study = tmp_path / "odd.yaml"
    study.write_text(f"name: odd\nmodel: {{path: {coarse_femodel}}}\ncontroller: {{attitude: false}}\n"
                     "history: {kind: step, steps: 2, step_s: 0.10003}\n")
    status, _, err = cli("run", study, "--out", tmp_path / "out", "--no-progress")
    assert status == 2
    one_line(err, "command step = 0.10003 s is not a whole number of control samples")
    assert not list((tmp_path / "out").rglob("*.h5")) and not list((tmp_path / "out").rglob("*.writing"))


def test_a_text_file_that_is_no_deck(tmp_path, cli, one_line):
    junk = tmp_path / "junk.bdf"
    junk.write_text("hello: [1\n")
    status, out, err = cli("solve", junk, "--sol", "103", "--out", tmp_path / "o")
    assert status == 2 and out == ""
    one_line(err, "junk.bdf: pyNastran could not read the deck", "HELLO")


# ------------------------------------------------------------------------------- generated study files
_PATHS = ["name", "plant", "model.preset", "model.hinge", "model.petal_hinge_hz", "reduction.cutoff_hz",
          "reduction.damping", "controller.control_hz", "controller.delay_fraction", "controller.substeps",
          "controller.stiffness", "history.kind", "history.amplitude_m", "history.steps", "history.step_s",
          "history.attitude_rad", "output.decimate", "structure.hinge_hz", "feedforward.stiffness", "colour",
          "history.colour", "variants", "checks", "quick"]
_VALUES = (st.none() | st.booleans() | st.integers(-10 ** 12, 10 ** 12) | st.floats() | st.text(max_size=10)
           | st.lists(st.floats() | st.integers(-5, 5), max_size=4) | st.dictionaries(st.text(max_size=5), st.integers(), max_size=2))


@settings(derandomize=True, max_examples=120, deadline=None)
@given(st.dictionaries(st.sampled_from(_PATHS), _VALUES, max_size=6))
def test_generated_study_files_give_one_line(tmp_path_factory, entries):
    """Random study files (known and unknown keys, values of any type, NaN, huge numbers), each with a model
    file that does not exist: the run ends with status 2 and one error line naming the study file or the
    model, never another exception."""
    from activemirror.cli import main

    data: dict = {"model": {"path": "missing-femodel.h5"}}
    for dotted, value in entries.items():
        head, _, key = dotted.partition(".")
        if key:
            section = data.setdefault(head, {})
            if isinstance(section, dict):
                section[key] = value
        else:
            data[head] = value
    folder = tmp_path_factory.mktemp("gen")
    study = folder / "gen.yaml"
    study.write_text(yaml.safe_dump(data, allow_unicode=True))
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        status = main(["run", str(study), "--out", str(folder / "out"), "--no-progress"])
    assert status == 2
    line = _single_line(err.getvalue())
    assert str(study) in line or "model" in line, line


def _single_line(err: str) -> str:
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and len(lines[0]) < 600, err
    return lines[0]


@settings(derandomize=True, max_examples=60, deadline=None)
@given(st.lists(st.integers(0, 12), min_size=1, max_size=4))
def test_generated_grids_are_counted_before_expansion(sizes):
    """A grid of distinct values per parameter: refused with its exact size above the limit, else expanded to
    exactly that many points (itertools.product, the independent count)."""
    import itertools

    from activemirror.errors import ConfigError
    from activemirror.studies.sweep import sweep_from_dict

    names = ["history.seed", "controller.seed", "history.group", "output.decimate"][:len(sizes)]
    parameters = {p: list(range(1, n + 1)) for p, n in zip(names, sizes, strict=True)}
    data = {"name": "g", "study": {"model": {"preset": "coarse"}}, "design": {"parameters": parameters}}
    expected = len(list(itertools.product(*parameters.values())))
    if 0 in sizes:
        with pytest.raises(ConfigError, match="a grid needs a non-empty list"):
            sweep_from_dict(data, source="g.yaml", max_points=100)
    elif expected > 100:
        with pytest.raises(ConfigError, match=f"g.yaml: the grid design has {expected} points"):
            sweep_from_dict(data, source="g.yaml", max_points=100)
    else:
        assert len(sweep_from_dict(data, source="g.yaml", max_points=100).points) == expected


@pytest.mark.parametrize("name", ["../escape", "a/b", "x" * 101, ".hidden", "", "sp ace"])
def test_study_names_that_are_no_file_names(tmp_path, cli, one_line, name):
    study = tmp_path / "n.yaml"
    study.write_text(yaml.safe_dump({"name": name, "model": {"preset": "coarse"}}))
    status, _, err = cli("run", study, "--out", tmp_path / "out")
    assert status == 2
    one_line(err, "n.yaml: name = ", "it names the result files")
    assert not (tmp_path / "out").exists() and not (tmp_path.parent / "escape.h5").exists()


def test_a_run_too_large_to_record_is_refused_before_its_first_step(tmp_path):
    """100 000 hour-long steps at 4 kHz on 186 actuators: about 2·10⁷ GB of histories (8 fields of 8 bytes per
    actuator and sample), refused by the recorder's plan; nothing is written."""
    from activemirror.errors import ConfigError
    from activemirror.studies.engine.recorder import Recorder

    rec = Recorder(186, 2.5e-4, 3600.0, decimate=1, path=tmp_path / "results" / "huge.h5")
    with pytest.raises(ConfigError, match=r"huge.h5: 100000 command steps of 14400000 samples, kept every 1, make "
                       r"1.7\de\+07 GB of histories, more than the .* GB (of memory|free on its disk); keep fewer"):
        rec.plan(100_000)
    assert not (tmp_path / "results").exists()
    Recorder(186, 2.5e-4, 0.5, decimate=4, path=tmp_path / "results" / "ok.h5").plan(400)  # a long study: fine


def test_a_deck_that_is_not_utf8(tmp_path, cli, one_line):
    deck = tmp_path / "latin.bdf"
    deck.write_bytes("SOL 103\nCEND\nBEGIN BULK\n$ caf\u00e9\nGRID,1,,0.,0.,0.\nENDDATA\n".encode("latin-1"))
    status, _, err = cli("solve", deck, "--sol", "103", "--out", tmp_path / "o")
    assert status == 2
    one_line(err, "latin.bdf: not UTF-8 text: byte 0xe9 at byte offset 29 (line 4)", "save the deck as UTF-8")


def test_far_more_workers_than_cpus():
    import os

    from activemirror.errors import ConfigError
    from activemirror.studies.sweep import dask_map

    many = 4 * (os.cpu_count() or 1) + 1
    with pytest.raises(ConfigError, match=f"--workers {many}: more worker processes than 4 per CPU"):
        dask_map([1], abs, workers=many)
