"""One policy, two claim sources: on the predictor path the junction entry gate, the creep check
and the candidates all read the learned claims, and the procedure potential is never asked."""

from __future__ import annotations

import numpy as np

import sffaudit.policies.sff.potential as potential_mod
from sffaudit.policies import make_policy
from sffaudit.predictor.online import PredictorClaims
from sffaudit.sff import SffConfig
from tests.policies.test_sff import EGO, _drive, _place, _red_light_runner_setup


def _spy(monkeypatch):
    """Count the procedure potential's calls from `EgoPotential` and record, per call of the
    predictor's claims, the ego's reaction time and the footprint margin (the real functions
    run)."""
    procedure_calls, learned = [], []
    for name in ("ego_rho_for_rows", "ego_rho_for_accels"):
        real = getattr(potential_mod, name)

        def counted(*a, _real=real, _name=name, **k):
            procedure_calls.append(_name)
            return _real(*a, **k)

        monkeypatch.setattr(potential_mod, name, counted)
    real_rho = PredictorClaims.rho_for_rows

    def recorded(self, states, rows, lanes, config, **k):
        learned.append((float(k["ego_reaction_s"]), config.margin_m))
        return real_rho(self, states, rows, lanes, config, **k)

    monkeypatch.setattr(PredictorClaims, "rho_for_rows", recorded)
    return procedure_calls, learned


def test_entry_gate_and_creep_read_the_predictor_claims(monkeypatch):
    procedure_calls, learned = _spy(monkeypatch)
    w, t_green, lane_e, ce, lane_c, cc = _red_light_runner_setup()
    rm, g = w.road_map, w.geometry
    w._step = int(round(t_green / w.config.dt_s))
    w._light_state[:] = w._timing.states(t_green)
    # the ego approaches a green junction while a car crosses on the other road
    s_e = float(rm.lane_length_m[lane_e]) + g.zone_in[ce, cc] - 45.0
    s_c = float(rm.lane_length_m[lane_c]) + g.zone_in[cc, ce] - 30.0
    _place(w, EGO, lane_e, s_e, 8.0)
    _place(w, 1, lane_c, s_c, 9.0)
    w.flags[1] = 0
    w.driver.dest_lane[EGO] = int(rm.successors(ce)[0])
    w.driver.dest_lane[1] = int(rm.successors(cc)[0])
    w.driver.dest_s[[EGO, 1]] = 40.0
    w.driver.light_lane[1] = lane_c
    w.driver.ignore_light[1] = True
    obs = w._observe()
    pol = make_policy("sff", claimed_sets="predictor")
    pol.reset(obs)
    entry_s = pol.tuning.entry_reaction_s
    obs, decisions, hit = _drive(w, pol, obs, 80)
    assert procedure_calls == []  # no rule fell back to the procedure's claims
    gate = [r for r, _ in learned if r == entry_s]
    assert gate, "the entry gate never asked the predictor's claims"
    assert any(r == pol.ego_reaction_s for r, _ in learned)  # and the candidates did
    # the creep check: the audit-size margin, on the learned claims
    pot = pol._potential
    st, rows = obs.states, np.array([obs.ego_index, 1])
    before = len(learned)
    clear = pot.creep_clear(st, rows, 0.5, obs.t_s, np.asarray(obs.route_lanes), obs.lights)
    assert isinstance(clear, bool) and procedure_calls == []
    assert learned[before:] == [(pol.ego_reaction_s, min(SffConfig().margin_m,
                                                         pot.config.margin_m))]
