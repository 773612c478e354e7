"""The sff policy's rationales cite exactly the decision's binding actor and potential, and the
audit's consistency check flags a rationale that does not (`consistency._rationale_check`)."""

from __future__ import annotations

import re
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from sffaudit.audit.consistency import _rationale_check
from sffaudit.log import read
from sffaudit.record import record_run


@pytest.fixture(scope="module")
def sff_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("rationale") / "sff.mcap"
    record_run(path, policy="sff", aggression="high", seed=101, steps=1200, force=True)
    return read(path)


def _steps(log) -> pd.DataFrame:
    return pd.DataFrame({"step": log.states.steps})


def test_every_rationale_cites_the_decision(sff_log):
    d = sff_log.decisions
    app, ok = _rationale_check(sff_log, _steps(sff_log))
    assert app.sum() == len(d.drop_duplicates("step"))
    assert ok.all()
    binding = d[d["binding_actor"] >= 0]
    assert len(binding) > 50  # the run has binding actors to cite
    small = binding[(binding["rho"] > 0) & (binding["rho"] < 5e-3)]
    for text, rho in zip(small["rationale"], small["rho"], strict=True):
        cited = float(re.search(r"rho = (\S+) m2s", text).group(1))
        assert cited > 0 and abs(cited - rho) <= 5e-3 * rho  # a small potential is not "0.00"


@pytest.mark.parametrize("tamper", ["actor", "rho", "claim_without_binder"])
def test_a_rationale_that_contradicts_its_decision_is_flagged(sff_log, tamper):
    d = sff_log.decisions.drop_duplicates("step").copy()
    # any positive potential (the dodge keeps them small in this run: max about 3e-6 m^2 s)
    binding = np.flatnonzero((d["binding_actor"] >= 0).to_numpy() & (d["rho"] > 0.0).to_numpy())
    k = int(binding[0])
    if tamper == "actor":
        d.iloc[k, d.columns.get_loc("binding_actor")] = int(d["binding_actor"].iloc[k]) + 1
    elif tamper == "rho":
        d.iloc[k, d.columns.get_loc("rho")] = 2.0 * float(d["rho"].iloc[k])
    else:
        d.iloc[k, d.columns.get_loc("binding_actor")] = -1
    app, ok = _rationale_check(SimpleNamespace(decisions=d), _steps(sff_log))
    row = int(np.searchsorted(sff_log.states.steps, int(d["step"].iloc[k])))
    assert app[row] and not ok[row]
    assert ok.sum() == app.sum() - 1
