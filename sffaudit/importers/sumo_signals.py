"""SUMO signal programs and right of way: which link of which junction each internal lane
belongs to, the junctions' `request` matrices, and the signal state of every link at every step.

A *link* is one connection across a junction. Its junction link index (the row of the
junction's `<request>` table) counts the connections of the junction's `incLanes`, lane by lane
in that order, each lane's connections in file order (the numbering `sumolib`'s
`Node.getLinkIndex` uses). A `<request index=i response=R foes=F>` row says link i must yield
to link j when character `R[n-1-j]` is "1" (SUMO writes link 0 rightmost).

Signal programs: a static `<tlLogic>` cycles through its phases; at time t [s] the cycle
position is (t - offset) mod cycle length (SUMO's convention for `offset`). The state string
has one character per TLS link index (`linkIndex` of a connection): `G` priority green, `g`
permissive green (the link must yield to its foes), `y`/`Y` yellow, `r`/`u` red, `o`/`O` off,
`s` stop sign. A program that is not static (actuated, delay based) depends on the traffic, so
its states must come from SUMO's tls-state output (`SaveTLSStates`), read by `read_tls_states`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sffaudit.importers.xmlstream import SumoInputError, XmlLimits, attr_float, attr_str, iter_xml
from sffaudit.log.types import LightState

_LIGHT_OF_CHAR = {
    "G": LightState.GREEN,
    "g": LightState.GREEN,
    "y": LightState.YELLOW,
    "Y": LightState.YELLOW,
    "r": LightState.RED,
    "u": LightState.RED,
}
MAJOR_STATES = frozenset("GMO")  # link states that never yield (priority green, major, off-major)


def light_of(chars: np.ndarray) -> np.ndarray:
    """LightState (int8) of each SUMO link-state character; anything else (o, O, s, w) is OFF."""
    out = np.full(chars.shape, LightState.OFF, dtype=np.int8)
    for ch, state in _LIGHT_OF_CHAR.items():
        out[chars == ch] = state
    return out


@dataclass(frozen=True)
class TlProgram:
    """One `<tlLogic>`: id, type, offset [s], phase durations (P,) [s] and state strings."""

    tl_id: str
    kind: str
    offset_s: float
    durations_s: np.ndarray
    states: tuple[str, ...]

    def phase_at(self, t_s: np.ndarray) -> np.ndarray:
        """Phase index (T,) at simulation times t_s (T,) [s] of a static program."""
        ends = np.cumsum(self.durations_s)
        pos = np.mod(np.asarray(t_s, dtype=np.float64) - self.offset_s, ends[-1])
        return np.minimum(np.searchsorted(ends, pos, side="right"), len(self.states) - 1)


def program_from_attrs(
    attrs: dict[str, str], phases: list[dict[str, str]], path: Path
) -> TlProgram:
    """A `TlProgram` from the `<tlLogic>` attributes and its `<phase>` attributes."""
    what = "network"
    tl = attr_str(attrs, "id", path, what)
    if not phases:
        raise SumoInputError(f"{what} file {path} gives tlLogic {tl!r} no phases.")
    durations = np.array([attr_float(p, "duration", path, what) for p in phases])
    states = tuple(attr_str(p, "state", path, what) for p in phases)
    if np.any(durations <= 0) and np.sum(durations) <= 0:
        raise SumoInputError(f"{what} file {path} gives tlLogic {tl!r} a cycle of length 0.")
    if len({len(s) for s in states}) != 1:
        raise SumoInputError(
            f"{what} file {path} gives tlLogic {tl!r} phase states of different lengths."
        )
    return TlProgram(
        tl_id=tl,
        kind=attrs.get("type", "static"),
        offset_s=attr_float(attrs, "offset", path, what, 0.0),
        durations_s=durations,
        states=states,
    )


@dataclass(frozen=True)
class TlsStates:
    """SUMO's recorded signal states: per tl id, the times (K,) [s] and state strings (K,)."""

    times_s: dict[str, np.ndarray]
    states: dict[str, list[str]]

    def at(self, tl: str, t_s: np.ndarray) -> np.ndarray:
        """Record index (T,) in force at times t_s (T,) [s]; -1 before the first record."""
        return np.searchsorted(self.times_s[tl], t_s + 1e-6, side="right") - 1


def read_tls_states(path: str | Path, limits: XmlLimits | None = None) -> TlsStates:
    """SUMO's tls-state output (`<timedEvent type="SaveTLSStates">`): `<tlsState time id
    state>` records, streamed. Raises `SumoInputError`."""
    path = Path(path)
    what = "tls-state"
    times: dict[str, list[float]] = {}
    states: dict[str, list[str]] = {}
    saw_root = False
    for event, tag, attrs in iter_xml(path, frozenset({"tlsStates", "tlsState"}), what, limits):
        if event == "end":
            continue
        assert attrs is not None
        if tag == "tlsStates":
            saw_root = True
            continue
        tl = attr_str(attrs, "id", path, what)
        t = attr_float(attrs, "time", path, what)
        if times.get(tl) and t < times[tl][-1]:
            raise SumoInputError(f"{what} file {path} has times going backwards for tl {tl!r}.")
        times.setdefault(tl, []).append(t)
        states.setdefault(tl, []).append(attr_str(attrs, "state", path, what))
    if not saw_root:
        raise SumoInputError(
            f"{what} file {path} has no <tlsStates> element; is it SUMO tls-state output?"
        )
    return TlsStates({k: np.array(v) for k, v in times.items()}, states)


@dataclass(frozen=True)
class SignalTable:
    """Signal groups of the road map and how to light them: group g belongs to tl `tl_of[g]`
    and shows the state of TLS link `link_of[g]` (the first of its links)."""

    tl_of: tuple[str, ...]
    link_of: np.ndarray  # (G,) int64

    def lights(
        self,
        t_s: np.ndarray,
        programs: dict[str, TlProgram],
        recorded: TlsStates | None,
        where: str,
    ) -> np.ndarray:
        """LightState (T, G) int8 of every group at simulation times t_s (T,) [s]: from the
        recorded states when given (OFF before a tl's first record), else from the programs."""
        t_s = np.asarray(t_s, dtype=np.float64)
        out = np.full((t_s.shape[0], len(self.tl_of)), LightState.OFF, dtype=np.int8)
        for tl in sorted(set(self.tl_of)):
            cols = np.flatnonzero(np.array(self.tl_of) == tl)
            links = self.link_of[cols]
            if recorded is not None:
                if tl not in recorded.times_s:
                    raise SumoInputError(f"{where} has no states of traffic light {tl!r}.")
                table = _char_table(recorded.states[tl], links, f"{where}, tl {tl!r}")
                k = recorded.at(tl, t_s)
                rows = table[np.maximum(k, 0)]
                rows[k < 0] = "o"
            else:
                prog = programs[tl]
                if prog.kind != "static":
                    raise SumoInputError(
                        f"{where}: traffic light {tl!r} runs a {prog.kind!r} program whose "
                        "states depend on the traffic; pass --tls with SUMO's tls-state output."
                    )
                table = _char_table(list(prog.states), links, f"{where}, tl {tl!r}")
                rows = table[prog.phase_at(t_s)]
            out[:, cols] = light_of(rows)
        return out


def _char_table(states: list[str], links: np.ndarray, where: str) -> np.ndarray:
    """(K, len(links)) array of the characters of each state string at the given links."""
    width = min(len(s) for s in states)
    if links.size and int(links.max()) >= width:
        raise SumoInputError(f"{where} gives states shorter than link index {int(links.max())}.")
    table = np.array([list(s[:width]) for s in states], dtype="<U1").reshape(len(states), width)
    return table[:, links]
