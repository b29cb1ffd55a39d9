"""Budget presets: ``--budget`` and ``optimiser.budget`` pick quick, default or thorough settings."""

import dataclasses

import pytest
from test_cli import SCENARIO as CLI_SCENARIO

from shiproute_jax.cli import main
from shiproute_jax.cli.parser import build_parser
from shiproute_jax.cli.solve import load_problem_from, with_budget
from shiproute_jax.config import BUDGETS, OptimiserConfig
from shiproute_jax.errors import ShiprouteError
from shiproute_jax.io.scenario import load_scenario
from shiproute_jax.io.shipped import demo_scenario_path

SCENARIO = CLI_SCENARIO.replace("rounds = 6\n", "")  # the CLI tests' plane scenario, no budget keys of its own


def _proposals(config: OptimiserConfig) -> int:
    return (config.rounds + config.refine_rounds) * config.steps_per_round


@pytest.fixture()
def scenario(tmp_path):
    def write(extra: str = "") -> str:
        path = tmp_path / "scenario.toml"
        path.write_text(SCENARIO + extra)
        return str(path)

    return write


def test_default_is_the_defaults_and_quick_and_thorough_bracket_it():
    default, quick, thorough = (OptimiserConfig.preset(name) for name in ("default", "quick", "thorough"))
    assert default == OptimiserConfig() == OptimiserConfig.from_table({"budget": "default"})
    assert OptimiserConfig.from_table({}) == default
    assert quick.rounds < default.rounds < thorough.rounds
    assert thorough.rounds == 3 * default.rounds
    assert _proposals(quick) == pytest.approx(_proposals(default) / 3, rel=0.1)
    assert list(BUDGETS) == ["quick", "default", "thorough"]
    for preset in (quick, thorough):  # only the budget changes
        assert dataclasses.replace(preset, **BUDGETS["default"]) == default


def test_explicit_keys_override_the_preset():
    config = OptimiserConfig.from_table({"budget": "quick", "rounds": 7, "seed": 9})
    assert config.rounds == 7 and config.seed == 9
    assert config.steps_per_round == BUDGETS["quick"]["steps_per_round"]
    assert OptimiserConfig.preset("thorough", rounds=2).rounds == 2


def test_a_bad_budget_key_is_refused_in_one_line_naming_the_presets():
    with pytest.raises(ShiprouteError) as error:
        OptimiserConfig.from_table({"budget": "fast"}, "ship.toml")
    message = str(error.value)
    assert message.startswith("ship.toml: optimiser.budget = 'fast'") and "\n" not in message
    assert all(repr(name) in message for name in BUDGETS)
    with pytest.raises(ShiprouteError, match="optimiser.budget"):
        OptimiserConfig.from_table({"budget": 3})


def _problem(args):
    return load_problem_from(build_parser().parse_args(args))


def test_the_flag_reaches_the_problem(scenario):
    path = scenario()
    assert _problem(["solve", path, "--out", "r.json"]).optimiser == OptimiserConfig(seed=3)
    quick = _problem(["solve", path, "--out", "r.json", "--budget", "quick"]).optimiser
    assert quick == OptimiserConfig.preset("quick", seed=3)
    thorough = _problem(["sweep", path, "--out", "s.json", "--alpha", "0.5", "--budget", "thorough"]).optimiser
    assert thorough == OptimiserConfig.preset("thorough", seed=3)


def test_the_scenarios_explicit_keys_override_the_flag(scenario):
    path = scenario("rounds = 6\n")
    config = _problem(["solve", path, "--out", "r.json", "--budget", "thorough"]).optimiser
    assert config.rounds == 6 and config.refine_rounds == BUDGETS["thorough"]["refine_rounds"]


def test_the_flag_replaces_the_scenarios_budget(scenario):
    base = load_scenario(scenario())
    chosen = dataclasses.replace(base, optimiser={**base.optimiser, "budget": "thorough"})
    assert with_budget(chosen, None).optimiser["budget"] == "thorough"
    assert with_budget(chosen, "quick").optimiser == {"seed": 3, "budget": "quick"}


def test_the_demo_flag_replaces_the_shipped_budget():
    shipped = load_scenario(demo_scenario_path())
    assert {"rounds", "steps_per_round"} <= set(shipped.optimiser)
    assert with_budget(shipped, None) is shipped
    optimiser = with_budget(shipped, "quick", shipped=True).optimiser
    assert optimiser["budget"] == "quick" and "rounds" not in optimiser and "steps_per_round" not in optimiser
    assert optimiser["seed"] == shipped.optimiser["seed"]


def test_the_scenario_key_picks_the_preset_and_the_flag_replaces_it(scenario):
    path = scenario('budget = "quick"\nrounds = 6\n')
    config = _problem(["solve", path, "--out", "r.json"]).optimiser
    assert config == OptimiserConfig.preset("quick", seed=3, rounds=6)
    config = _problem(["solve", path, "--out", "r.json", "--budget", "thorough"]).optimiser
    assert config == OptimiserConfig.preset("thorough", seed=3, rounds=6)
    with pytest.raises(ShiprouteError, match="optimiser.budget"):
        load_scenario(scenario('budget = "fast"\n'))


@pytest.mark.parametrize("command", ["solve", "sweep", "demo"])
def test_a_bad_flag_is_refused_in_one_line(command, scenario, tmp_path, capsys):
    args = [command] + ([scenario()] if command != "demo" else []) + ["--out", str(tmp_path / "r.json")]
    code = main(args + ["--budget", "fast"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert "--budget" in err and all(name in err for name in BUDGETS)
