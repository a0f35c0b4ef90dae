"""``modpilot eval``, ``modpilot suite`` and ``modpilot suite-compare``: a pilot judged on seeded flights,
on a battery of named conditions, and several pilots' suites side by side. The defaults of eval are
those training.evaluate and ship-module judge a module by (training.config)."""
from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from modpilot.training.config import DEFAULT_NOISE_SCALE, EVAL_EPISODES, EVAL_SEED

from .common import ctrl_c_says


def add_parser(sub) -> None:
    e = sub.add_parser(
        "eval", help="evaluate a module or a chain of modules on seeded flights",
        description="Fly MODULE (or a chain MODULE MODULE ...: one per mission, handed over at each "
        "mission's success) deterministically on seeded flights and report success, failures and scores. "
        "By default each module flies the scenario and missions it was trained on; --scenario, --mission "
        "and --aircraft fly it on anything else.")
    e.add_argument("modules", nargs="+", metavar="MODULE",
                   help="module folder(s): written by modpilot train / ship-module, or a guidance module "
                   "(modules/baseline/pursuit-track)")
    e.add_argument("--episodes", type=int, default=EVAL_EPISODES, help="flights (default: %(default)s)")
    e.add_argument("--seed", type=int, default=EVAL_SEED, help="episode i uses seed SEED + i (default: %(default)s)")
    e.add_argument("--noise", type=float, default=DEFAULT_NOISE_SCALE,
                   help="start-noise scale N of Table 4 (default: %(default)s)")
    e.add_argument("--alt-offset-ft", type=float, default=0.0, help="start altitude offset (Experiment 4: 4000)")
    e.add_argument("--scenario", metavar="NAME|FILE",
                   help="fly this scenario (e.g. track-any, approach-any) instead of the missions' own")
    e.add_argument("--mission", nargs="+", metavar="NAME|FILE",
                   help="judge by these missions, one per module or one for all (e.g. track-hold); "
                   "default: the missions the modules were trained on")
    e.add_argument("--aircraft", help="fly the modules on this UAV (e.g. uav_type2 for a type 1 module)")
    e.add_argument("--link", nargs="+", metavar="FAMILY",
                   help="fly on degraded telemetry: link families as modpilot train --link takes them (a shipped "
                   "name -- gentle, degraded: training/links/ -- a TOML file with a [link] table, or its fields as "
                   "JSON, e.g. '{\"own_delay_s\": [0, 1], \"target_report_hz\": 1}'); ranges drawn per episode, "
                   "one family per episode with equal odds when several are given (docs/scenarios.md: the link); "
                   "judged on the true state")
    e.add_argument("--after-success-s", type=float, default=0.0, metavar="S",
                   help="keep flying S seconds after the success and report how long the condition held")
    e.add_argument("--json", action="store_true", help="print the report as JSON")
    e.add_argument("--csv", metavar="FILE", help="also write one row per episode to FILE")
    e.add_argument("--save-trajectories", metavar="DIR",
                   help="write one flight record per episode (for modpilot plot / export-acmi)")
    e.set_defaults(run=run_eval)

    s = sub.add_parser(
        "suite", help="fly a pilot on a battery of named conditions (generalist, robust, paper) and tabulate",
        description="Fly a pilot -- module folders (a module, or a chain and its modules), a graph's modules, "
        "or a baseline -- on every condition of a suite (a scenario, missions and an episode count each) and "
        "print one row per condition: success, crash / overtake / near miss / timeout, median time to "
        "success, share of the window after the first success in which the condition held, closest approach "
        "after it, final D, AA and altitude difference, control effort and fuel. A module flies the "
        "conditions of its mission kind; a chain also flies the combined ones. Shipped suites: "
        "generalist, robust, paper (training/suites/*.toml).")
    src = s.add_mutually_exclusive_group(required=True)
    src.add_argument("modules", nargs="*", default=[], metavar="MODULE", help="module folder(s), chain order")
    src.add_argument("--graph", metavar="FILE", help="fly the modules of a module graph (e.g. modules/type1.toml)")
    src.add_argument("--baseline", choices=("pursuit", "hands-off"),
                     help="a baseline: the classical guidance modules (modules/baseline) or neutral stick at "
                     "trim throttle")
    s.add_argument("--suite", default="generalist", metavar="NAME|FILE",
                   help="suite name or .toml path (default: %(default)s)")
    s.add_argument("--episodes", type=int, metavar="K", help="episodes per condition (default: the suite's)")
    s.add_argument("--seed", type=int, default=50_000,
                   help="condition c, episode i uses seed SEED + 1000 c + i (default: %(default)s, disjoint "
                   "from the training seeds)")
    s.add_argument("--aircraft", help="fly on this UAV (default: the graph's or the modules' own; baselines: "
                   "uav_type1); a graph made for another aircraft is refused")
    s.add_argument("--only", nargs="+", metavar="NAME", help="fly only these conditions (by name)")
    s.add_argument("--workers", type=int, default=2, help="worker processes (default: %(default)s)")
    s.add_argument("--json", action="store_true", help="print the table as JSON on stdout")
    s.add_argument("--out", metavar="DIR", help="write DIR/suite.json (with every episode), suite.md and suite.png")
    s.set_defaults(run=run_suite)

    c = sub.add_parser("suite-compare", help="several suite results side by side: a Markdown table and a picture",
                       description="Read the suite.json that `modpilot suite --out DIR` wrote, for several pilots, "
                       "and print one row per condition with each pilot's success (and the share of the window "
                       "after success in which the condition held).")
    c.add_argument("dirs", nargs="+", metavar="DIR", help="folders written by modpilot suite --out")
    c.add_argument("--paired", action="store_true",
                   help="two folders of the same suite and --seed: compare flight by flight (B = the second "
                   "against A = the first): the difference in success with its 95 %% paired-bootstrap interval "
                   "and McNemar's exact p per condition and overall, and on the flights both succeeded the "
                   "medians of time to success, window held, closest approach, stick travel and fuel "
                   "(training.paired)")
    c.add_argument("--json", action="store_true", help="--paired: print the comparison as JSON")
    c.add_argument("--png", metavar="FILE", help="also draw the outcomes side by side into FILE")
    c.add_argument("--title", default="", help="the picture's title")
    c.set_defaults(run=run_suite_compare)

    ps = sub.add_parser("plan-suite", help="random mission plans flown by the plan graphs: each item kind reached?",
                        description="Fly a plan suite (training/suites/waypoints.toml: random plans of 3-8 items in "
                        "calm and rough air, over the link families) in-process with real JSBSim: each plan drawn "
                        "from its seed, flown by the aircraft's plan graph (modules/typeN-plan.toml) as the "
                        "companion flies it and judged item by item as the vehicle judges it (sitl/plan.py). "
                        "Prints per condition the plans whose every item was reached, the crashes and the follows "
                        "held, and per item kind the share reached (training.plan_suite).")
    ps.add_argument("--suite", default="waypoints", help="a plan suite: a name of training/suites/ or a file "
                    "(default: %(default)s)")
    ps.add_argument("--aircraft", nargs="+", default=["uav_type1", "uav_type2"],
                    help="the aircraft, each with its shipped plan graph (default: both types)")
    ps.add_argument("--plan-graph", metavar="FILE", help="fly this plan graph instead (one aircraft)")
    ps.add_argument("--flights", type=int, help="plans per condition and aircraft (default: the suite's)")
    ps.add_argument("--seed", type=int, default=60_000, help="the first plan's seed (default: %(default)s)")
    ps.add_argument("--workers", type=int, default=1, help="processes (default: %(default)s)")
    ps.add_argument("--json", metavar="FILE", help="also write every flight as JSON here")
    ps.add_argument("--markdown", metavar="FILE", help="also write the tables as Markdown here")
    ps.set_defaults(run=run_plan_suite)

    m = sub.add_parser("modules", help="the shipped modules and graphs: kind, mission, aircraft, mode, cost, suite",
                       description="List every shipped module (its folder under modules/: `modpilot eval NAME` flies "
                       "it) with its kind, missions, aircraft, flight mode, the learner that made it and its CPU "
                       "cost, and its suite figure from its card (suite.md); then every graph (`modpilot demo "
                       "--graph NAME`) with its aircraft and modules. Read from the modules' own files "
                       "(modpilot.catalogue).")
    m.add_argument("--json", action="store_true", help="print the catalogue as JSON")
    m.add_argument("--kind", help="only modules of this kind (guidance, learned, residual, sac)")
    m.set_defaults(run=run_modules)


@ctrl_c_says("plan-suite")
def run_plan_suite(args: argparse.Namespace, console: Console) -> int:
    from modpilot.demo import shipped_plan_graph
    from modpilot.training.plan_suite import condition_table, item_table, load_plan_suite, markdown
    from modpilot.training.plan_suite import run_plan_suite as fly

    suite = load_plan_suite(args.suite)
    if args.flights is not None and args.flights <= 0:
        raise ValueError(f"--flights {args.flights}: expected a positive count")
    if args.plan_graph and len(args.aircraft) != 1:
        raise ValueError("--plan-graph flies one aircraft: give --aircraft NAME")
    graphs = {a: str(args.plan_graph) if args.plan_graph else str(shipped_plan_graph(a)) for a in args.aircraft}
    total = len(args.aircraft) * len(suite.conditions) * (args.flights or suite.flights)
    console.print(f"plan suite {suite.name}: {total} plans ({', '.join(args.aircraft)}; seeds {args.seed}..)",
                  highlight=False)
    rows = fly(suite, args.aircraft, graphs, args.flights, args.seed, args.workers,
               progress=lambda done, n: console.print(f"  {done}/{n} plans flown", highlight=False)
               if done % 10 == 0 or done == n else None)
    t = Table(title=f"plan suite {suite.name}")
    for col in ("aircraft", "condition", "plans", "every item reached", "crash", "follows held"):
        t.add_column(col)
    for c in condition_table(rows):
        t.add_row(c["aircraft"], c["condition"], str(c["plans"]), f"{c['complete']} ({c['complete'] / c['plans']:.0%})",
                  str(c["crash"]), f"{c['follows_held']} of {c['follows']}")
    console.print(t)
    k = Table(title="per item kind")
    for col in ("aircraft", "item kind", "items", "reached"):
        k.add_column(col)
    for i in item_table(rows):
        k.add_row(i["aircraft"], i["kind"], str(i["items"]), f"{i['reached']} ({i['share']:.1%})")
    console.print(k)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    if args.markdown:
        Path(args.markdown).write_text(markdown(rows, suite, args.seed))
    return 0


def _check_episodes(args) -> None:
    if args.episodes is not None and args.episodes <= 0:
        raise ValueError(f"--episodes {args.episodes}: expected a positive count")


# Ctrl-C: the flights so far are dropped
@ctrl_c_says("the evaluation stopped; no report, nothing written")
def run_eval(args: argparse.Namespace, console: Console) -> int:
    from modpilot.training.evaluate import evaluate
    from modpilot.training.sensing import load_links

    from modpilot.progress import episode_progress

    _check_episodes(args)
    link = load_links(args.link) if args.link else None  # a bad family: before any module loads
    with episode_progress(args.episodes, "evaluating") as on_episode:
        report = evaluate(args.modules, episodes=args.episodes, seed=args.seed, noise_scale=args.noise,
                          alt_offset_ft=args.alt_offset_ft, record=bool(args.save_trajectories),
                          on_episode=on_episode, missions=args.mission, scenario=args.scenario,
                          aircraft=args.aircraft, after_success_s=args.after_success_s, sensor=link)
    if args.save_trajectories:
        from modpilot.companion.contract import module_name

        from modpilot.records import save_flight

        names = [module_name(m) for m in args.modules]
        for row, samples in zip(report.rows, report.trajectories):
            save_flight(Path(args.save_trajectories) / f"episode-{row['seed']}.json", samples, names,
                        label=f"{' -> '.join(names)}, seed {row['seed']}: {row['reason']}")
    if args.csv:
        with open(args.csv, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=[k for k in report.rows[0] if k != "drawn"], extrasaction="ignore")
            w.writeheader()
            w.writerows(report.rows)
    if args.json:
        print(json.dumps(report.to_dict(with_rows=False), indent=2))
        return 0
    table = Table(title=escape(
        f"{' -> '.join(args.modules)} · {report.aircraft} · {' + '.join(report.missions)} · scenario "
        f"{report.scenario} · {report.episodes} episodes, seeds {report.seed}..{report.seed + report.episodes - 1}, "
        f"noise N={report.noise_scale:g}, altitude offset {report.alt_offset_ft:g} ft"
        + (f", link {' + '.join(args.link)}" if args.link else "")))
    table.add_column("figure")
    table.add_column("value", justify="right")
    table.add_row("score min / max / mean",
                  f"{report.min_score:.1f} / {report.max_score:.1f} / {report.mean_score:.1f}")
    table.add_row("success (condition)", f"{report.success_rate:.0%}")
    table.add_row("success (score >= R_s)", f"{report.score_success_rate:.0%}")
    for reason, count in report.reasons.items():
        table.add_row(f"ended by {reason.replace('_', ' ')}", str(count))
    if not math.isnan(report.handover_rate):
        table.add_row("handed over", f"{report.handover_rate:.0%}")
    table.add_row("mean final D (km)", f"{report.mean_final_distance_km:.2f}")
    held = [r["hold_share"] for r in report.rows if r.get("hold_share") is not None]
    if held:
        table.add_row(f"condition held after success ({args.after_success_s:g} s)", f"{sum(held) / len(held):.0%}")
    console.print(table)
    return 0


# Ctrl-C: the workers are stopped (training.suite_runner)
@ctrl_c_says("the suite stopped, its worker processes with it; no table, nothing written")
def run_suite(args: argparse.Namespace, console: Console) -> int:

    from modpilot.companion.modules import load_graph
    from modpilot.training.suite import load_suite, markdown_table, table_columns, format_cell, row_cells
    from modpilot.training.suite_runner import PilotSet, as_json, run_suite

    from modpilot.progress import episode_progress

    _check_episodes(args)
    suite = load_suite(args.suite, episodes=args.episodes)
    if args.only:
        known = [c.name for c in suite.conditions]
        missing = [n for n in args.only if n not in known]
        if missing:
            raise ValueError(f"--only {missing}: no such condition in suite {suite.name!r}; expected among {known}")
    aircraft = args.aircraft
    if args.graph:
        from modpilot.companion.modules import check_graph_aircraft

        modules = tuple(str(spec.path) for spec in load_graph(args.graph))
        aircraft = check_graph_aircraft(args.graph, aircraft)  # the graph's own, unless told
    else:
        modules = tuple(args.modules)
    pilot_set = PilotSet(modules=modules, baseline=args.baseline, aircraft=aircraft)
    total = sum(c.episodes for c in suite.conditions if not args.only or c.name in args.only)
    with episode_progress(total, f"suite {suite.name}: {pilot_set.label}") as on_episode:
        result = run_suite(suite, pilot_set, seed=args.seed, workers=args.workers,
                           on_progress=lambda name, row: on_episode(row), only=args.only)
    if args.out:
        from modpilot.training.suite_plots import suite_chart

        out = Path(args.out).expanduser()
        out.mkdir(parents=True, exist_ok=True)
        (out / "suite.json").write_text(json.dumps(as_json(result, with_episodes=True), indent=1))
        (out / "suite.md").write_text(_markdown(result, markdown_table))
        suite_chart([as_json(result)], out / "suite.png")
    if args.json:
        print(json.dumps(as_json(result), indent=2))
        return 0
    o = result["overall"]
    table = Table(title=escape(f"suite {result['suite']} · {result['pilot']} · {result['aircraft']} · "
                               f"seed {result['seed']} · overall success {format_cell(o['success'], '%')} "
                               f"of {o['episodes']} flights"))
    cols = table_columns()
    # a narrow terminal gets the outcome columns alone (condition .. held); a wide one, a file or a pipe all
    shown = [i for i, (key, _, _) in enumerate(cols) if console.width >= WIDE_TABLE_COLUMNS or key in NARROW_KEYS]
    for i in shown:
        _, header, fmt = cols[i]
        table.add_column(header, justify="left" if fmt == "s" else "right")
    for row in result["rows"]:
        cells = row_cells(row)
        table.add_row(*(escape(cells[i]) for i in shown))
    console.print(table)
    if len(shown) < len(cols):
        console.print(f"(a terminal of {console.width} columns shows the outcomes; {WIDE_TABLE_COLUMNS} or more show "
                      "closest approach, final geometry, stick rate and fuel too, as does --out DIR's suite.md)",
                      highlight=False)
    if result["skipped"]:
        console.print(escape(f"skipped (no given module flies their missions): {', '.join(result['skipped'])}"),
                      highlight=False)
    if args.out:
        console.print(f"written: {args.out}/suite.json, suite.md, suite.png", highlight=False)
    return 0


WIDE_TABLE_COLUMNS = 180  # a suite table's every column fits from this terminal width on
NARROW_KEYS = {"condition", "episodes", "success", "success_interval", "crash", "overtake", "near_miss", "timeout",
               "time_to_success_s", "hold_share"}


def _markdown(result: dict, markdown_table) -> str:
    o = result["overall"]
    head = (f"# suite {result['suite']}: {result['pilot']} on {result['aircraft']}\n\n"
            f"seed {result['seed']}, {o['episodes']} flights, overall success {o['success']:.1%}, "
            f"condition held after success measured over {result['after_success_s']:g} s\n\n")
    skipped = f"\n\nskipped: {', '.join(result['skipped'])}\n" if result["skipped"] else "\n"
    return head + markdown_table(result["rows"]) + skipped


def run_suite_compare(args: argparse.Namespace, console: Console) -> int:
    from modpilot.training.suite import compare_markdown

    results = []
    for d in args.dirs:
        path = Path(d).expanduser() / "suite.json"
        if not path.is_file():
            raise ValueError(f"{d}: no suite.json (expected a folder written by `modpilot suite --out`)")
        results.append(json.loads(path.read_text()))
    if args.paired:
        from modpilot.training.paired import compare_results, paired_markdown

        if len(results) != 2:
            raise ValueError(f"--paired compares two folders (A then B), got {len(results)}")
        comparison = compare_results(*results, *args.dirs)
        print(json.dumps(comparison, indent=1) if args.json else paired_markdown(comparison))
        return 0
    print(compare_markdown(results))
    if args.png:
        from modpilot.training.suite_plots import suite_chart

        suite_chart(results, args.png, title=args.title)
    return 0



def run_modules(args: argparse.Namespace, console: Console) -> int:
    from rich.table import Table

    from modpilot.catalogue import catalogue

    data = catalogue()
    if args.kind:
        kinds = sorted({m["kind"] for m in data["modules"]})
        if args.kind not in kinds:
            raise ValueError(f"--kind {args.kind!r}: the shipped modules' kinds are {kinds}")
        data["modules"] = [m for m in data["modules"] if m["kind"] == args.kind]
    if args.json:
        print(json.dumps(data, indent=1))
        return 0
    table = Table(title="shipped modules (modpilot eval NAME)")
    for column in ("module", "kind", "missions", "aircraft", "mode", "learner", "CPU-min", "suite"):
        table.add_column(column)
    for m in data["modules"]:
        suite = m["suite"]
        table.add_row(m["name"], m["kind"], ", ".join(m["missions"]), m["aircraft"], m["flight_mode"], m["learner"],
                      "" if m["cpu_minutes"] is None else f"{m['cpu_minutes']:.1f}",
                      "" if suite is None else f"{suite['suite']}: {suite['success']:.1%} of {suite['flights']}")
    console.print(table)
    graphs = Table(title="graphs (modpilot demo --graph NAME)")
    for column in ("graph", "aircraft", "modules"):
        graphs.add_column(column)
    for g in data["graphs"]:
        graphs.add_row(g["name"], g["aircraft"] or "any", (" -> " if g.get("kind") != "plan" else " · ").join(
            g["modules"]) + (" (a plan graph: modpilot demo --plan-graph NAME)" if g.get("kind") == "plan" else ""))
    console.print(graphs)
    return 0
