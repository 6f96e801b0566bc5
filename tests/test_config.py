"""The configuration's schema (sins_cli/config/schema.py): the reference in docs/configuration.md, conf/ and
OmegaConf agree with it; the address parser; the checks named by a field's metadata."""

import dataclasses
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from sins_cli.config import ConfigError, Name, check_name, compose_config, group_options, parse_address
from sins_cli.config import reference
from sins_cli.config.checks import check_section, float_keys
from sins_cli.config.compose import _compose_raw
from sins_cli.config.schema import SinsConfig, SinsSettings, SystemSpec

REFERENCE = Path(__file__).resolve().parents[1] / "docs" / "configuration.md"


def _leaves(data, prefix=""):
    for k, v in data.items():
        if isinstance(v, dict) and k not in ("systems", "sequences", "sins_grid", "readings"):
            yield from _leaves(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}"


def test_the_documented_reference_is_the_schemas():
    """A key added to the schema (or a doc changed) without regenerating docs/configuration.md fails here."""
    assert reference.DOCUMENT == REFERENCE
    assert reference.readme_block(REFERENCE.read_text()) == reference.markdown()


def test_every_key_of_conf_has_its_line_in_the_reference():
    block = reference.readme_block(REFERENCE.read_text())
    for experiment in group_options("experiment"):
        data = OmegaConf.to_container(_compose_raw([f"experiment={experiment}"]), resolve=False)
        for key in _leaves(data):
            assert f"| `{key}` |" in block, (experiment, key)


@pytest.mark.parametrize("experiment", group_options("experiment"))
def test_every_experiment_fits_the_structured_schema(experiment):
    """OmegaConf's own merge into the Structured Config accepts every composed experiment, and
    our strict check finds nothing either."""
    cfg = compose_config([f"experiment={experiment}"])
    data = OmegaConf.to_container(cfg, resolve=True)
    check_section(SinsConfig, data)
    merged = OmegaConf.merge(OmegaConf.structured(SinsConfig), data)
    assert OmegaConf.to_container(merged, throw_on_missing=True)["sins"]["max_cases"] == data["sins"]["max_cases"]


def test_schema_registered_in_the_config_store():
    from hydra.core.config_store import ConfigStore

    compose_config([])
    stored = ConfigStore.instance().load("sins_schema.yaml")
    assert OmegaConf.get_type(stored.node) is SinsConfig


def test_every_field_has_a_one_line_doc():
    def walk(cls):
        for f in dataclasses.fields(cls):
            doc = f.metadata.get("doc")
            assert doc and "\n" not in doc and "issue" not in doc.lower(), (cls.__name__, f.name)
            if dataclasses.is_dataclass(f.type) or isinstance(f.default_factory, type):
                walk(f.default_factory)
    walk(SinsConfig)


def test_float_keys_are_the_sections_floats():
    keys = float_keys()
    assert "world.width" in keys and "robot.collision_distance" in keys and "params.goal_gain" in keys
    assert "sins.alpha" in keys and "sins.max_cases" not in keys and "seed" not in keys
    assert not any(k.startswith(("systems", "experiment")) for k in keys)


def test_an_integer_for_a_float_key_is_stored_as_a_float():
    cfg = compose_config(["world.width=60", "params.goal_gain=[0,2]"])
    assert cfg.world.width == 60.0 and isinstance(cfg.world.width, float)
    assert [type(x) for x in cfg.params.goal_gain] == [float, float]
    # inside a mapping of records a value stays as written (the results store's hashes have it so)
    assert compose_config([]).systems.static15.noise_persistence == 3
    assert isinstance(compose_config([]).systems.static15.noise_persistence, int)


@pytest.mark.parametrize("text, want", [
    ("tcp://host:8786", ("tcp", "host", 8786)),
    ("host", ("tcp", "host", 8786)),
    ("10.0.0.2:9000", ("tcp", "10.0.0.2", 9000)),
    ("tls://[::1]:1", ("tls", "::1", 1)),
    ("ws://sched.example.org", ("ws", "sched.example.org", 8786)),
])
def test_parse_address(text, want):
    assert parse_address(text) == want


@pytest.mark.parametrize("text", ["", "tcp://", "http://h:1", "h:0", "h:65536", "h:123456", "a b", "tcp://h/x",
                                  "[::1", 5, None])
def test_parse_address_refuses(text):
    with pytest.raises(ConfigError, match=r"^executor.address: must be a dask scheduler address"):
        parse_address(text)


def test_bad_address_is_one_config_error():
    with pytest.raises(ConfigError, match=r"^executor.address: must be a dask scheduler address .*'h:0'"):
        compose_config(["executor=dask", "executor.address=h:0"])


def test_check_name_and_its_older_spelling():
    check_name("set2", "--experiment")
    Name()("beyond_main", "--experiment")
    for bad in ("../x", ".hidden", "", "a" * 201, 3):
        with pytest.raises(ConfigError, match=r"^--experiment: must be a name of letters"):
            check_name(bad, "--experiment")
        with pytest.raises(ConfigError, match=r"^--experiment: must be a name of letters"):
            Name()(bad, "--experiment")


@pytest.mark.parametrize("override, message", [
    ("sins.max_cases=1001", "sins.max_cases: must be >= 1 and <= 1000, got 1001"),
    ("world.width=0", "world.width: must be > 0.0, got 0"),
    ("sins.lam=1.5", "sins.lam: must be >= 0.0 and <= 1.0, got 1.5"),
    ("overwrite=2", "overwrite: must be true or false, got 2"),
    ("world.width='60'", "world.width: must be a finite number, got '60'"),
    ("world.shortest_path=1", "world.shortest_path: must be true or false, got 1"),
    ("robot.collision_distance=x", "robot.collision_distance: must be a finite number or null, got 'x'"),
    ("params.noise_persistence=[0.5,15.0]", "params.noise_persistence: min must be >= 1, got 0.5"),
    ("++sins.foo=2", "sins.foo: unknown key"),
    ("++world.widht=2", "world.widht: unknown key (did you mean width?)"),
    ("experiment=set3 experiment.sins_grid={sins.max_cases:[0]}", "experiment.sins_grid.sins.max_cases: must be >= 1 and <= 1000, "
                                                  "got 0"),
    ("+systems.x={kind:sins,sins:{lam:2}}", "systems.x.sins.lam: must be >= 0.0 and <= 1.0, got 2"),
    ("+systems.x={kind:sins,sins:{max_case:2}}", "systems.x.sins.max_case: unknown sins setting (did you mean "
                                                 "max_cases?)"),
    ("+systems.x={kind:random,goal_gain:1}", "systems.x.goal_gain: unknown key for a random system"),
    ("report.formats=[png,pdf]", "report.formats[1]: must be one of png, svg, got 'pdf'"),
    ("report.formats=[svg]", "report.formats: must list png (the report shows and embeds it), got ['svg']"),
    ("report.formats=[]", "report.formats: must not be empty"),
])
def test_messages_name_the_key_and_the_rule(override, message):
    with pytest.raises(ConfigError) as err:
        compose_config(override.split(" "))
    assert str(err.value) == message


def test_every_sins_setting_is_a_field():
    assert set(compose_config([]).sins) == {f.name for f in dataclasses.fields(SinsSettings)}


def test_schema_words_are_the_kernels():
    """The config words the schema allows are the ones model.names maps to kernel codes."""
    from sins_cli.config.schema import PARAM_NAMES
    from sins_cli.model import names

    choices = {f.name: f.metadata.get("choices") for f in dataclasses.fields(SinsSettings)}
    assert PARAM_NAMES == names.PARAM_NAMES
    assert set(choices["rho_velocity"]) == set(names.RHO_CHOICES)
    assert set(choices["reinforce_weights"]) == set(names.WEIGHT_CHOICES)
    assert set(choices["reinforce_align"]) == set(names.ALIGN_CHOICES)
    assert set(choices["retrieval"]) == set(names.RETRIEVAL_MODES)
    from sins_cli.kernels import records
    from sins_cli.model.kinds import kinds

    coded = {k.name: k.code for k in kinds().values() if k.code is not None}
    assert coded == {"static": records.STATIC, "random": records.RANDOM, "sins": records.SINS, "lm": records.LM,
                     "bandit": records.BANDIT}
