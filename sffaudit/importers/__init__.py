"""Other tools' drives -> our log format. SUMO floating-car data first.

Imports `sffaudit.log` and `sffaudit.errors` only.
"""

from sffaudit.importers.sumo import ImportSummary, SumoDrive, SumoStep, import_sumo, load_sumo
from sffaudit.importers.xmlstream import SumoInputError

__all__ = ["ImportSummary", "SumoDrive", "SumoInputError", "SumoStep", "import_sumo", "load_sumo"]
