"""The subcommands' options fill their config dataclasses by field name, so the defaults are the configs' own."""
import argparse
import inspect
from dataclasses import fields, is_dataclass

import pytest
from rich.console import Console

from modpilot.cli import _parser
from modpilot.commands.common import config_from
from modpilot.commands.train import train_config
from modpilot.companion.runner import CompanionConfig
from modpilot.demo import DemoConfig
from modpilot.mavlink_defs.identity import PORT_STRIDE, ports
from modpilot.monitor import MonitorConfig
from modpilot.sitl.vehicle import VehicleConfig
from modpilot.training.config import TrainConfig


def parse(*argv: str) -> argparse.Namespace:
    return _parser().parse_args(list(argv))


def subparser(name: str) -> argparse.ArgumentParser:
    return next(a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction)).choices[name]


@pytest.mark.parametrize("argv, cls, computed", [
    (["sitl"], VehicleConfig, {}),
    (["companion"], CompanionConfig, {"vehicle": "uav0"}),
    (["demo"], DemoConfig, {}),
    (["monitor"], MonitorConfig, {}),
])
def test_an_empty_command_line_gives_the_configs_defaults(argv, cls, computed):
    assert config_from(cls, parse(*argv), **computed) == cls()


def test_train_without_options_is_the_default_train_config():
    assert train_config(parse("train", "--run-dir", "~/r"), Console(quiet=True)) == TrainConfig(run_dir="~/r")


@pytest.mark.parametrize("command, cls, by_hand", [
    ("train", TrainConfig, {"mission", "from_scratch", "no_progress"}),
    ("sitl", VehicleConfig, set()),
    ("companion", CompanionConfig, {"module", "graph", "summary_json"}),
    ("demo", DemoConfig, {"timeout", "quiet"}),
    ("monitor", MonitorConfig, {"listen", "once", "json", "wait", "duration", "refresh_hz"}),
])
def test_every_option_is_a_field_or_said_to_be_handled_by_hand(command, cls, by_hand):
    """An option named unlike its field would never reach the config: each dest is a field, or one of the few
    the command computes."""
    dests = {a.dest for a in subparser(command)._actions if not isinstance(a, argparse._HelpAction)}
    # a learner's own section: --ppo-n-steps -> ppo.n_steps
    sections = {f"{f.name}.{g.name}" for f in fields(cls) if is_dataclass(f.default_factory)
                for g in fields(f.default_factory)}
    assert dests - {f.name for f in fields(cls)} - sections == by_hand


def test_train_options_reach_the_config_by_name():
    cfg = train_config(parse("train", "--run-dir", "r", "--mission", "track-hold", "--algo", "dagger", "--link",
                             "gentle", "degraded", "--privileged-teacher", "--no-curriculum", "--episodes", "30",
                             "--dagger-beta", "0.25"), Console(quiet=True))
    assert cfg.link == ["gentle", "degraded"] and cfg.privileged_teacher and not cfg.curriculum
    assert (cfg.episodes, cfg.env_steps, cfg.dagger_beta, cfg.missions) == (30, None, 0.25, ["track-hold"])
    assert cfg.eval_every == 10_000 and cfg.learning_rate == 1e-3 and cfg.residual_over is None  # dagger's own


def test_eval_and_ship_module_default_to_what_training_evaluates_and_ships_by():
    from modpilot.training.evaluate import evaluate
    from modpilot.training.ship import ship_module

    shipped = inspect.signature(ship_module).parameters
    for argv in (["eval", "m"], ["ship-module", "run", "out"]):
        args = parse(*argv)
        assert (args.episodes, args.seed, args.noise) == tuple(
            shipped[k].default for k in ("episodes", "seed", "noise_scale"))
    evaluated = inspect.signature(evaluate).parameters
    assert (evaluated["episodes"].default, evaluated["noise_scale"].default) == (100, 10.0)


def test_the_demo_flies_the_evaluations_start_noise_by_default():
    assert parse("demo").noise == DemoConfig().noise == 10.0  # README's and the demo tests' result


def test_the_ports_in_the_help_are_the_identity_modules():
    text = " ".join((subparser("sitl").description + subparser("companion").description
                     + subparser("monitor").description).split())
    assert f"127.0.0.1:{ports(0).gcs}" in text and f"127.0.0.1:{ports(0).companion}" in text
    assert f"tcp/127.0.0.1:{ports(0).zenoh}" in text and f"+ {PORT_STRIDE} N" in text


def test_the_reward_choices_are_the_rewards_variants():
    from modpilot.training.rewards import REWARD_VARIANTS

    [reward] = [a for a in subparser("train")._actions if a.dest == "reward"]
    assert tuple(reward.choices) == REWARD_VARIANTS
