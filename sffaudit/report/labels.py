"""Readable names of the run metrics, made from the metric registry's own name and unit.

`metric_label("min_ttc_s", "s")` is "min TTC [s]": the unit suffix of the name is dropped (the
registry's unit is shown instead, in brackets), abbreviations are spelt out once in `WORDS`, and
counts carry no unit. A metric registered later gets a readable name without an edit here.
"""

from __future__ import annotations

# Words of metric names as a reader says them; a word not listed stays as it is.
WORDS = {
    "ttc": "TTC",
    "ca": "(const. accel.)",
    "thw": "time headway",
    "drac": "required deceleration",
    "rss": "RSS",
    "sff": "SFF",
    "rho": "ρ",
    "lon": "longitudinal",
    "lat": "lateral",
    "abs": "absolute",
    "mag": "magnitude",
    "accel": "acceleration",
}
# Phrases of several words, replaced before the single words.
PHRASES = {
    ("time", "rho", "positive"): "time with ρ > 0",
    ("at", "fault"): "at-fault",
    ("red", "light"): "red-light",
    ("accident", "free"): "accident-free",
    ("ego", "is", "comfortable"): "ego comfortable",
    ("rss", "sff"): "RSS-SFF",
}
# Name suffixes that only repeat the unit.
UNIT_SUFFIXES = ("mps3", "mps2", "mps", "radps2", "radps", "rad", "m", "s")
# Registry units as printed; units not listed print as registered.
UNIT_TEXT = {
    "m/s^2": "m/s²",
    "m/s^3": "m/s³",
    "rad/s^2": "rad/s²",
    "m^2": "m²",
    "m^2 s": "m²·s",
}
UNITLESS = frozenset({"count", "bool", ""})


def unit_text(unit: str) -> str:
    """A registry unit as shown to a reader ('' for counts and flags)."""
    return "" if unit in UNITLESS else UNIT_TEXT.get(unit, unit)


def metric_label(name: str, unit: str) -> str:
    """'min_ttc_s', 's' -> 'min TTC [s]'; 'collisions', 'count' -> 'collisions' (no unit for
    counts, nor when the name ends in its unit: 'accident_free_steps')."""
    words = name.split("_")
    if len(words) > 1 and words[-1] in UNIT_SUFFIXES:
        words = words[:-1]
    out: list[str] = []
    i = 0
    while i < len(words):
        for phrase, text in PHRASES.items():
            if tuple(words[i : i + len(phrase)]) == phrase:
                out.append(text)
                i += len(phrase)
                break
        else:
            out.append(WORDS.get(words[i], words[i]))
            i += 1
    shown = "" if words and words[-1] == unit else unit_text(unit)
    return " ".join(out) + (f" [{shown}]" if shown else "")
