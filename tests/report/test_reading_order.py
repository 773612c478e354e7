"""report.html reads top-down for a reviewer: the verdict first, configuration last, readable
metric names, a table for records such as the vehicle blueprints, and a collision picture
centred on the contact."""

from __future__ import annotations

import dataclasses
import re
from html.parser import HTMLParser

import numpy as np

from sffaudit.metrics import REGISTRY
from sffaudit.report.html_report import HEADLINE_METRICS, render_html
from sffaudit.report.labels import metric_label


class _Sections(HTMLParser):
    def __init__(self):
        super().__init__()
        self.ids: list[str] = []

    def handle_starttag(self, tag, attrs):
        if tag == "section":
            self.ids.append(dict(attrs).get("id", ""))


def _sections(page: str) -> list[str]:
    p = _Sections()
    p.feed(page)
    return p.ids


def test_verdict_first_configuration_last(result):
    ids = _sections(render_html(result, {}, "abc"))
    assert ids[0] == "verdict"
    config = [ids.index(s) for s in ("identity", "parameters", "audit-config")]
    others = [i for i, s in enumerate(ids) if s not in ("identity", "parameters", "audit-config")]
    assert min(config) > max(others)  # nothing but configuration after the first config table
    assert ids.index("timeline") < ids.index("blame") < ids.index("trace")


def test_verdict_says_what_happened_who_was_at_fault_when_and_consistency(result):
    page = render_html(result, {}, "abc")
    verdict = page.split("id='verdict'", 1)[1].split("</section>", 1)[0]
    c = result.collisions[0]
    assert "1 collision" in verdict
    assert "The ego was at fault in 1 of 1 collisions." in verdict
    assert f"Worst moment: t = {c.t_s:.2f} s (step {c.step})" in verdict
    assert "Consistency check FLAGGED: 1 of 400 compared steps" in verdict  # the fixture's one
    ok = dataclasses.replace(
        result, consistency={"n_compared": 400, "n_flagged": 0, "trusted": True}
    )
    verdict = render_html(ok, {}, "abc").split("id='verdict'", 1)[1].split("</section>", 1)[0]
    assert (
        "Consistency check passed: the recorded decisions match the recomputed ones at all 400"
        in verdict
    )


def test_flagged_consistency_and_no_collision_are_said(result):
    calm = dataclasses.replace(
        result, collisions=[], consistency={"n_compared": 50, "n_flagged": 3, "trusted": False}
    )
    verdict = render_html(calm, {}, "abc").split("id='verdict'", 1)[1].split("</section>", 1)[0]
    assert "Nobody was at fault: there was no collision." in verdict
    assert "Consistency check FLAGGED: 3 of 50" in verdict
    assert "Worst moment: t = " in verdict  # the lowest margin or highest potential instead


def test_metric_names_are_readable_with_units():
    assert metric_label("min_ttc_s", "s") == "min TTC [s]"
    assert metric_label("max_drac_mps2", "m/s^2") == "max required deceleration [m/s²]"
    assert metric_label("collisions", "count") == "collisions"
    assert metric_label("accident_free_steps", "steps") == "accident-free steps"
    for name in REGISTRY.names:  # every registered metric: no snake_case, its unit shown
        spec = REGISTRY.spec(name)
        label = metric_label(name, spec.unit)
        assert "_" not in label, label
        if spec.unit not in ("count", "bool", "steps"):
            assert label.endswith("]"), label


def test_cards_carry_readable_names_not_registry_names(result):
    page = render_html(result, {}, "abc")
    cards = page.split("id='kpis'", 1)[1].split("</section>", 1)[0]
    names = re.findall(r"<div class='n'>(.*?)</div>", cards)
    assert names and not [n for n in names if "_" in n]
    assert "min TTC [s]" in names
    assert not any(f">{n}<" in cards for n in HEADLINE_METRICS if "_" in n)


def test_blueprints_are_a_table_not_a_dict_repr(result):
    blueprints = [
        {"name": "sedan", "kind": 0, "length_m": 4.7, "max_brake_mps2": 8.0},
        {"name": "fire_engine", "kind": 3, "length_m": 9.0, "max_brake_mps2": 5.5},
    ]
    meta = dataclasses.replace(
        result.log.meta, scenario={**result.log.meta.scenario, "blueprints": blueprints}
    )
    res = dataclasses.replace(result, log=dataclasses.replace(result.log, meta=meta))
    params = render_html(res, {}, "abc").split("id='parameters'", 1)[1].split("</section>", 1)[0]
    assert "{" not in params and "&#x27;length_m&#x27;" not in params
    table = params.split("<h3>blueprints</h3>", 1)[1].split("</table>", 1)[0]
    header = re.findall(r"<th>(.*?)</th>", table)
    assert header[:2] == ["name", "kind"] and "length_m" in header
    rows = re.findall(r"<tr>(.*?)</tr>", table)[1:]
    assert len(rows) == 2 and "fire_engine" in rows[1] and "9" in rows[1]


def test_collision_picture_is_centred_on_the_contact(result):
    from sffaudit.report.html_collisions import CLOSE_UP_HALF_WINDOW_M, collision_cards
    from sffaudit.report.html_moments import SceneMaker

    c = result.collisions[0]
    snap = result.log.states.at(c.row)
    xa, ya = float(snap.x[snap.index_of(c.a_id)]), float(snap.y[snap.index_of(c.a_id)])
    maker = SceneMaker(result)
    contact = dataclasses.replace(c, x=xa + 3.0, y=ya - 2.0)
    (card,) = collision_cards(result, maker, [contact])
    ax = maker._renderer.ax
    assert np.mean(ax.get_xlim()) == xa + 3.0 and np.mean(ax.get_ylim()) == ya - 2.0
    assert np.diff(ax.get_xlim())[0] == 2 * CLOSE_UP_HALF_WINDOW_M
    assert "claimed sets" in card and "#0" in card and "#1" in card
    # without a contact point: centred between the two vehicles, both in the picture
    collision_cards(result, maker, [dataclasses.replace(c, x=float("nan"), y=float("nan"))])
    xb = float(snap.x[snap.index_of(c.b_id)])
    assert np.mean(ax.get_xlim()) == (xa + xb) / 2.0
    lo, hi = ax.get_xlim()
    assert lo < min(xa, xb) and max(xa, xb) < hi
