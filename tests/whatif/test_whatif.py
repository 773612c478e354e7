"""`sffaudit whatif` on constructed logs with closed-form answers, and its command line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sffaudit.cli import main
from sffaudit.errors import ConfigError
from sffaudit.log import read
from sffaudit.whatif import compare, replay
from sffaudit.whatif.idm import IdmParams, idm_accel
from tests.audit.scenes import constant, straight_road, write_scene

V_MPS, BRAKE, REACTION_S, LENGTH = 10.0, 8.0, 0.5, 4.7


@pytest.fixture(scope="module")
def rear_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Leader (ego, 0) standing at x = 0; follower (1) from x = -60 at 10 m/s, never braking:
    contact at t = 5.53 s (step 111)."""
    return write_scene(
        tmp_path_factory.mktemp("whatif") / "rear.mcap",
        straight_road(),
        [constant(0.0, 0.0, 0.0, 0.0), constant(-60.0, 0.0, 0.0, 10.0)],
        [0, 0],
        160,
    )


def _gap_m(step: int) -> float:
    return 60.0 - LENGTH - V_MPS * step * 0.05


def test_follower_procedure_from_a_step_stops_at_the_closed_form_distance(rear_log: Path) -> None:
    log = read(rear_log)
    stop_m = V_MPS * REACTION_S + V_MPS**2 / (2 * BRAKE)  # 11.25 m
    for step in (40, 80, 88):  # the last one: avoidability's last step (tests/audit/test_avoid)
        got = compare(log, replay(log, step, actor=1, response="procedure"))
        assert got["counterfactual"]["contact"] is None
        assert abs(got["counterfactual"]["min_distance_m"] - (_gap_m(step) - stop_m)) < 1e-6
        assert got["logged"]["contact"]["step"] == 111 and got["logged"]["contact"]["other"] == 0
    late = compare(log, replay(log, 89, actor=1, response="procedure"))
    assert late["counterfactual"]["contact"] is not None
    brake = compare(log, replay(log, 98, actor=1, response="brake"))
    assert brake["counterfactual"]["contact"] is None
    assert abs(brake["counterfactual"]["min_distance_m"] - (_gap_m(98) - 6.25)) < 1e-6


def test_reactive_follower_brakes_for_the_leader(rear_log: Path) -> None:
    log = read(rear_log)
    logged = compare(log, replay(log, 40, actor=0, response="procedure", others="logged"))
    assert logged["counterfactual"]["contact"] is not None  # a standing car cannot escape
    reactive = compare(log, replay(log, 40, actor=0, response="procedure", others="reactive"))
    assert reactive["counterfactual"]["contact"] is None
    assert reactive["counterfactual"]["min_distance_m"] > 0.5


def test_idm_stops_short_of_a_standing_car_and_keeps_its_desired_speed() -> None:
    one = np.ones(1)
    p = IdmParams(v0_mps=10 * one, a_max_mps2=1.5 * one, b_mps2=3 * one, headway_s=1.5 * one,
                  max_brake_mps2=8 * one)
    v, gap, dt = np.array([10.0]), 80.0, 0.05
    for _ in range(2000):  # 100 s towards a car standing 80 m ahead
        a = idm_accel(p, v, np.array([gap]), np.zeros(1))
        v = np.maximum(v + a * dt, 0.0)
        gap -= float(v[0]) * dt
    assert 1.5 < gap < 2.5 and v[0] < 0.05  # stops at about s0 = 2 m
    assert abs(idm_accel(p, np.array([10.0]), np.array([np.inf]), np.zeros(1))[0]) < 1e-12


def test_bad_requests_are_refused(rear_log: Path) -> None:
    log = read(rear_log)
    with pytest.raises(ConfigError, match="step 999 is not in the log"):
        replay(log, 999)
    with pytest.raises(ConfigError, match="no actor id 7"):
        replay(log, 10, actor=7)


def test_cli_writes_an_mcap_the_reader_opens_and_the_comparison(
    rear_log: Path, tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "wi"
    main(["whatif", str(rear_log), "--step", "80", "--actor", "1", "-o", str(out)])
    said = capfd.readouterr().out
    assert "counterfactual: no contact, min distance 4.05 m" in said
    cf = read(out / "counterfactual.mcap")
    assert cf.meta.policy == "whatif-procedure" and int(cf.states.steps[0]) == 80
    data = json.loads((out / "comparison.json").read_text())
    col = cf.states.column(1)
    assert np.allclose(cf.states.x[:, col], data["counterfactual"]["trajectory"]["x"])
    assert (out / "comparison.png").read_bytes()[:4] == b"\x89PNG"
    for argv, msg in (
        (["--step", "999"], "step 999 is not in the log"),
        (["--step", "10", "--actor", "7"], "no actor id 7"),
    ):
        with pytest.raises(SystemExit) as exited:
            main(["whatif", str(rear_log), *argv, "-o", str(tmp_path / "bad")])
        assert exited.value.code == 2
        err = capfd.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and msg in err


def test_sff_policy_response_stops_behind_the_standing_leader(rear_log: Path) -> None:
    log = read(rear_log)
    got = compare(log, replay(log, 20, actor=1, response="sff", horizon_s=6.0))
    assert got["counterfactual"]["contact"] is None
    speed = np.array(got["counterfactual"]["trajectory"]["speed_mps"])
    assert speed[-1] < 1.0  # it slowed down for the standing car instead of driving into it
