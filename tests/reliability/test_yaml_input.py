"""activemirror.yaml_input against hostile files: every bad file is one ConfigError line naming the file and
the place (byte offset, line, key path), within a bounded time; good files load as PyYAML's safe loader reads
them (the independent reference)."""

import math
import time

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from activemirror.errors import ConfigError, NastranImportError
from activemirror.yaml_input import MAX_DEPTH, MAX_NODES, load_yaml, parse_yaml, short_repr


def alias_bomb(levels: int, key: str = "x") -> str:
    """The billion-laughs document: each level a list of nine aliases of the one before (9**levels values)."""
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, levels)]
    return "\n".join(lines) + f"\n{key}: *a{levels - 1}\n"


def test_latin1_and_utf16_files_name_the_byte_offset(tmp_path):
    latin = tmp_path / "latin.yaml"
    latin.write_bytes("name: caf\u00e9\n".encode("latin-1"))
    with pytest.raises(ConfigError, match=r"latin.yaml: not UTF-8 text: byte 0xe9 at byte offset 9 \(line 1\)"):
        load_yaml(latin, "study")
    utf16 = tmp_path / "utf16.yaml"
    utf16.write_bytes("name: x\n".encode("utf-16"))  # with its byte-order mark 0xff 0xfe
    with pytest.raises(ConfigError, match=r"utf16.yaml: not UTF-8 text: byte 0xff at byte offset 0"):
        load_yaml(utf16, "study")
    bom = tmp_path / "bom.yaml"
    bom.write_bytes("name: x\n".encode("utf-8-sig"))  # a UTF-8 byte-order mark is UTF-8
    assert load_yaml(bom) == {"name": "x"}


def test_duplicate_keys_are_named_with_both_lines():
    with pytest.raises(ConfigError, match=r"s.yaml: line 3: key 'steps' given twice \(first on line 2\)"):
        parse_yaml("history:\n  steps: 2\n  steps: 3\n", "s.yaml")
    # a merge key (<<) may be overridden: that is YAML, not a duplicate
    assert parse_yaml("a: &a {x: 1}\nb:\n  <<: *a\n  x: 2\n") == {"a": {"x": 1}, "b": {"x": 2}}


@pytest.mark.parametrize("levels", [6, 9])
def test_alias_bombs_are_refused_while_read(levels):
    """9**6 = 531441 values (the message once printed all of them), 9**9 (once ran for minutes): both refused
    as the aliases are composed (at line 6, the first list beyond the limit), in well under a second, with a
    short message."""
    start = time.perf_counter()
    with pytest.raises(ConfigError, match=f"bomb.yaml: line 6: expands to more than {MAX_NODES} values") as err:
        parse_yaml(alias_bomb(levels, "history"), "bomb.yaml")
    assert time.perf_counter() - start < 2.0 and len(str(err.value)) < 200
    assert MAX_NODES < 9 ** 6


def test_a_few_aliases_are_fine():
    assert parse_yaml(alias_bomb(3)) == yaml.safe_load(alias_bomb(3))  # 729 values


@pytest.mark.parametrize("text", ["[" * 50_000 + "]" * 50_000, "".join("  " * i + f"k{i}:\n" for i in range(5000)),
                                  "a: " + "{b: " * 100 + "1" + "}" * 100])
def test_deep_nesting_is_refused_without_recursion_error(text):
    with pytest.raises(ConfigError, match=f"deep.yaml: line [0-9]+: nested deeper than {MAX_DEPTH} levels"):
        parse_yaml(text, "deep.yaml")


def test_recursive_alias_and_bad_syntax_are_one_line():
    with pytest.raises(ConfigError, match="r.yaml: line 1: an alias inside the value it names"):
        parse_yaml("a: &a [1, *a]\n", "r.yaml")
    with pytest.raises(ConfigError, match=r"b.yaml: not valid YAML: line 2, column 1: expected ',' or '\]'") as err:
        parse_yaml("a: [1, 2\n", "b.yaml")
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(("text", "where"), [("history: {step_s: .nan}", "history.step_s = nan"),
                                             ("history:\n  amplitude_m: -.inf\n", "history.amplitude_m = -inf"),
                                             ("history: {attitude_rad: [0, .Inf, 0]}", r"history.attitude_rad\[1\] = inf")])
def test_non_finite_numbers_are_named_by_key_path(text, where):
    with pytest.raises(ConfigError, match=f"s.yaml: {where}: must be a finite number"):
        parse_yaml(text, "s.yaml")


def test_missing_folder_and_the_caller_s_error_class(tmp_path):
    with pytest.raises(ConfigError, match="none.yaml: sweep file not found"):
        load_yaml(tmp_path / "none.yaml", "sweep")
    with pytest.raises(ConfigError, match="is not a file; give the study file"):
        load_yaml(tmp_path, "study")
    bad = tmp_path / "c.yaml"
    bad.write_bytes(b"components: {a: {pids: [1]}}\ncomponents: {}\n")
    with pytest.raises(NastranImportError, match="c.yaml: line 2: key 'components' given twice"):
        load_yaml(bad, "component", error=NastranImportError)


def test_short_repr_keeps_messages_short():
    assert short_repr("x" * 1000).endswith("…") and len(short_repr("x" * 1000)) == 80
    assert short_repr(list(range(10 ** 6))).endswith("(1000000 items)")
    assert short_repr(1.5) == "1.5"


# ------------------------------------------------------------------------------------------- property-based
_keys = st.text(st.characters(codec="utf-8", categories=("L", "N")), min_size=1, max_size=8)
_scalars = (st.none() | st.booleans() | st.integers(-10 ** 9, 10 ** 9)
            | st.floats(allow_nan=False, allow_infinity=False) | st.text(max_size=12))
_documents = st.recursive(_scalars, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(_keys, inner, max_size=4),
                          max_leaves=25)


@settings(derandomize=True, max_examples=150, deadline=None)
@given(_documents)
def test_valid_documents_load_as_pyyaml_reads_them(data):
    """Any finite document written by PyYAML's dumper loads to what PyYAML's own safe loader gives."""
    text = yaml.safe_dump(data, allow_unicode=True)
    assert parse_yaml(text) == yaml.safe_load(text)


@settings(derandomize=True, max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(max_size=200) | st.text(max_size=200).map(lambda s: s.encode("utf-8", "surrogatepass")))
def test_any_bytes_load_or_give_one_config_error_line(tmp_path_factory, raw):
    """Random bytes and text: either data, or a ConfigError of one line that names the file; nothing else."""
    path = tmp_path_factory.mktemp("h") / "fuzz.yaml"
    path.write_bytes(raw)
    try:
        data = load_yaml(path, "study")
    except ConfigError as err:
        text = str(err)
        assert text.startswith(f"{path}: ") and "\n" not in text and len(text) < 400
    else:
        assert data == yaml.safe_load(raw.decode("utf-8").removeprefix("\ufeff")) or _has_nan(data)


def _has_nan(data) -> bool:
    """True if ``data`` holds a NaN (NaN != NaN, so equal documents compare unequal)."""
    if isinstance(data, float):
        return math.isnan(data)
    if isinstance(data, dict):
        return any(_has_nan(v) for v in data.values())
    if isinstance(data, list):
        return any(_has_nan(v) for v in data)
    return False


@settings(derandomize=True, max_examples=80, deadline=None)
@given(st.lists(st.sampled_from(["[", "]", "{", "}", "&a ", "*a", ", ", ": ", "\n", "- ", "x", "<<: *a\n", "'"]),
                max_size=60))
def test_structural_noise_never_escapes_as_another_exception(tokens):
    try:
        parse_yaml("".join(tokens), "noise.yaml")
    except ConfigError as err:
        assert str(err).startswith("noise.yaml: ") and "\n" not in str(err)


def test_doctests():
    import doctest

    import activemirror.yaml_input as module

    result = doctest.testmod(module)
    assert result.attempted >= 1 and result.failed == 0
