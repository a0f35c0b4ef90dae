"""The link model (sitl.link_model) on synthetic states, and the [link] table (sitl.link_spec)."""
import json
import math

import numpy as np
import pytest

from modpilot.sitl.errors import LinkError
from modpilot.sitl.link_model import GRADE, LIMITS, Link, LinkModel, LinkNoise
from modpilot.sitl.link_spec import LinkFamily, load_link, parse_link
from modpilot.sitl.sampling import Uniform
from modpilot.sitl.state import AircraftState

ZERO = AircraftState(*([0.0] * 17))


def state(t_s: float) -> AircraftState:
    """A state that says when it was true: latitude = t / 1000 deg, east velocity = t m/s."""
    return ZERO._replace(time_s=t_s, lat_deg=t_s / 1000.0, lon_deg=3.5, alt_m=8000.0, ve_mps=t_s, vn_mps=150.0)


def fly(model: LinkModel, seconds: float, step_s: float, seed: int = 0):
    """(t, own seen, target seen) at every sample; own and target alike true at t."""
    link = Link(model, np.random.default_rng(seed))
    out = [(0.0, *link.reset(0.0, state(0.0), state(0.0)))]
    for k in range(1, round(seconds / step_s) + 1):
        t = k * step_s
        out.append((t, *link.observe(t, state(t), state(t))))
    return out, link


def shown(s: AircraftState) -> float:
    return s.time_s  # when what is shown was true (noise leaves the time stamp alone)


@pytest.mark.parametrize("step_s", [0.2, 0.025])
def test_own_and_target_are_late_apart_and_the_target_is_held_between_reports(step_s):
    samples, _ = fly(LinkModel(own_delay_s=0.4, target_delay_s=1.0, target_report_hz=1.0), 10.0, step_s)
    for t, own, target in samples:
        assert shown(own) == pytest.approx(max(0.0, t - 0.4), abs=1e-9)
        assert shown(target) == pytest.approx(max(0.0, math.floor(t - 1.0 + 1e-9)), abs=1e-9)
    changes = [t for (_, _, a), (t, _, b) in zip(samples, samples[1:]) if a != b]
    assert changes == pytest.approx([2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0])  # one report per second


def test_a_delay_between_two_samples_shows_the_older_one():
    coarse, _ = fly(LinkModel(own_delay_s=0.3), 2.0, 0.2)  # the env: 0.3 s shows the state 0.4 s old
    assert [round(shown(o), 6) for t, o, _ in coarse][3:] == pytest.approx([t - 0.4 for t, _, _ in coarse][3:])
    fine, _ = fly(LinkModel(own_delay_s=0.3), 2.0, 0.025)  # the SITL in real time: 0.3 s exactly
    assert [shown(o) for t, o, _ in fine][20:] == pytest.approx([t - 0.3 for t, _, _ in fine][20:], abs=1e-9)


def test_a_report_rate_between_samples_reports_the_newest_sample_at_each_report_instant():
    samples, _ = fly(LinkModel(target_report_hz=1.5), 6.0, 0.2)
    reported = sorted({round(shown(tg), 6) for _, _, tg in samples})
    assert reported == pytest.approx([0.0, 0.6, 1.2, 2.0, 2.6, 3.2, 4.0, 4.6, 5.2, 6.0])  # at 0, 2/3, 4/3, 2 s ...


def test_noise_is_white_per_message_and_held_with_each_report():
    model = LinkModel(target_report_hz=1.0, noise=GRADE)
    samples, link = fly(model, 60.0, 0.2, seed=4)
    own_lat = [o.lat_deg for _, o, _ in samples]
    assert len(set(own_lat)) == len(own_lat)  # the own-ship: fresh noise in every message
    targets = [tg for _, _, tg in samples]
    assert len({(tg.lat_deg, tg.ve_mps) for tg in targets}) == 61  # a report per second, its noise held
    error_m = [(tg.lat_deg - shown(tg) / 1000.0) * 111_000 for tg in targets[::5]]
    assert 15 < np.std(error_m) < 45  # 30 m, 1 sigma (ADS-B grade)
    assert link.target_report_age_s(60.1) == pytest.approx(0.1)
    again, _ = fly(model, 60.0, 0.2, seed=4)
    assert again == samples  # from the generator alone


def test_a_perfect_link_shows_the_truth_itself_and_draws_nothing():
    rng = np.random.default_rng(1)
    before = rng.bit_generator.state
    link = Link(LinkModel(), rng)
    own, target = state(1.0), state(2.0)
    link.reset(0.0, own, target)
    assert link.observe(0.2, own, target) == (own, target) and link.observe(0.4, own, target)[0] is own
    assert rng.bit_generator.state == before


def test_dropouts_freeze_the_picture_for_their_length_at_their_rate():
    model = LinkModel(dropouts_per_min=2.0, target_dropouts_per_min=2.0, dropout_s=(0.5, 3.0))
    samples, _ = fly(model, 3600.0, 0.2, seed=7)

    def gaps(index):
        runs, run = [], 0
        for a, b in zip(samples, samples[1:]):
            if a[index] is b[index]:
                run += 1
            elif run:
                runs.append(run * 0.2)
                run = 0
        return runs
    own_gaps, target_gaps = gaps(1), gaps(2)
    assert 90 < len(own_gaps) < 150  # 2 per minute for an hour
    assert min(own_gaps) >= 0.2 and max(own_gaps) <= 3.2  # 0.5-3 s, seen in 0.2 s samples
    assert 200 < len(target_gaps) < 300  # the link's gaps and the target's own
    frozen = [(a[1] is b[1], a[2] is b[2]) for a, b in zip(samples, samples[1:])]
    assert all(target for own, target in frozen if own)  # the link down: both frozen
    assert any(target and not own for own, target in frozen)  # the target's reports alone


def test_after_a_gap_the_newest_state_arrives():
    samples, _ = fly(LinkModel(dropouts_per_min=6.0, dropout_s=(1.0, 1.0)), 600.0, 0.2, seed=3)
    for (t0, a, _), (t1, b, _) in zip(samples, samples[1:]):
        if a is not b:
            assert shown(b) == pytest.approx(t1)  # no delay: the truth of the moment, never a stale one


@pytest.mark.parametrize("field, value", [("own_delay_s", -0.1), ("own_delay_s", 1.5), ("target_delay_s", 2.5),
                                          ("target_delay_s", math.nan), ("target_report_hz", 0.2),
                                          ("dropouts_per_min", math.inf), ("dropout_s", (3.0, 1.0))])
def test_a_model_outside_its_limits_is_refused_naming_the_field(field, value):
    with pytest.raises(LinkError, match=field):
        LinkModel(**{field: value})
    with pytest.raises(LinkError, match="position_noise_m"):
        LinkNoise(position_noise_m=-1.0)


# --------------------------------------------------------------------------- the [link] table
@pytest.mark.parametrize("table, message", [
    ({"own_delay_s": -1.0}, r"link\.own_delay_s = -1\.0: expected 0\.\.1 s"),
    ({"own_delay_s": 1.5}, r"link\.own_delay_s = 1\.5: expected 0\.\.1 s"),
    ({"target_delay_s": [0.0, 2.5]}, r"link\.target_delay_s = \[0\.0, 2\.5\]: expected 0\.\.2 s"),
    ({"target_delay_s": [1.0, 0.5]}, r"lo <= hi; allowed: 0\.\.2 s"),
    ({"own_noise_grade": math.nan}, r"link\.own_noise_grade = nan: expected 0\.\.10"),
    ({"dropouts_per_min": math.inf}, r"link\.dropouts_per_min = inf: expected 0\.\.30"),
    ({"target_report_hz": [0.0, 2.0]}, r"target_report_hz = \[0\.0, 2\.0\]: expected 0\.5\.\.50 Hz \(0: a report"),
    ({"dropout_s": [0.5, 8.0]}, r"dropout_s = \[0\.5, 8\.0\]: expected 0\.1\.\.5 s"),
    ({"own_delay_s": "late"}, r"expected a number or a range \[lo, hi\] of them; allowed: 0\.\.1 s"),
    ({"own_delays": 0.4}, r"unknown field\(s\) link\.own_delays; .*Did you mean link\.'own_delay_s'\?"),
])
def test_a_bad_link_table_is_one_clear_error_naming_the_field_and_the_range(table, message):
    with pytest.raises(LinkError, match=message):
        parse_link(table, "my.toml")


def test_a_link_file_or_json_is_loaded_and_drawn_per_flight(tmp_path):
    path = tmp_path / "link.toml"
    path.write_text('description = "a busy radio"\n[link]\nown_delay_s = [0.0, 1.0]\ntarget_delay_s = 1.0\n'
                    'target_report_hz = [1.0, 2.0]\ndropout_s = 1.0\ntarget_noise_grade = [1.0, 4.0]\n')
    family = load_link(path)
    assert family.own_delay_s == Uniform(0.0, 1.0) and family.target_delay_s == 1.0 and family.dropout_s == (1.0, 1.0)
    assert load_link(json.dumps(family.as_dict())) == family  # the JSON form says the same
    model, drawn = family.draw_recorded(np.random.default_rng(5))
    assert set(drawn) == {"link.own_delay_s", "link.target_report_hz", "link.target_noise_grade"}  # fixed: no draw
    assert 0 <= model.own_delay_s <= 1 and model.target_delay_s == 1.0 and 1 <= model.target_report_hz <= 2
    k = drawn["link.target_noise_grade"]
    assert model.noise.target_position_noise_m == pytest.approx(30.0 * k) and model.noise.position_noise_m == 0
    assert family.draw(np.random.default_rng(5)) == model
    rng = np.random.default_rng(2)
    before = rng.bit_generator.state
    LinkFamily(own_delay_s=0.4).draw(rng)
    assert rng.bit_generator.state == before  # fixed numbers leave the generator alone
    path.write_text("[links]\nown_delay_s = 0.4\n")
    with pytest.raises(LinkError, match="Did you mean 'link'"):
        load_link(path)
    with pytest.raises(LinkError, match="cannot read link file"):
        load_link(tmp_path / "none.toml")
    with pytest.raises(LinkError, match="link JSON"):
        load_link("{own_delay_s: 1}")


def test_the_limits_name_what_a_module_can_hold():
    assert LIMITS["own_delay_s"].hi == 1.0 and LIMITS["target_delay_s"].hi == 2.0
    with pytest.raises(LinkError, match="own_delay_s"):
        LinkFamily(own_delay_s=Uniform(0.0, 1.2))


def test_a_shipped_family_is_loaded_by_its_name_as_from_its_file():
    from modpilot.sitl.link_spec import LINKS_DIR

    for name in ("gentle", "degraded"):
        assert load_link(name) == load_link(LINKS_DIR / f"{name}.toml") == load_link(f" {name}.toml ")
    assert load_link("degraded") != load_link("gentle")
    with pytest.raises(LinkError, match=r"unknown link family 'gentel' \(did you mean 'gentle'\?\)"):
        load_link("gentel")
    with pytest.raises(LinkError, match="cannot read link file"):  # a path is a path: no guessing
        load_link("no/such/link.toml")
