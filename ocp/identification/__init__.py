"""Identification of the arm's parameters from measured records (``ocp.identify``).

Modules, one job each: :mod:`.data` (the record: layouts, column map, CSV,
checks), :mod:`.paths` (parameter paths into the dataclasses), :mod:`.shooting`
(the arm with symbolic parameters, integrated with sensitivities),
:mod:`.fit` (multiple-shooting Gauss-Newton), :mod:`.result` (the result
type), :mod:`.modal_fit` (frequencies and damping from a free response, and
parameters fitted to them), :mod:`.experiment` (excitations and their Fisher
information).
"""

from .data import Record, as_record, read_csv
from .fit import identify
from .result import IdentifiabilityWarning, IdentificationResult

__all__ = ["identify", "IdentificationResult", "IdentifiabilityWarning", "Record", "as_record", "read_csv"]
