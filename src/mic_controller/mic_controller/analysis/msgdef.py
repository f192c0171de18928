"""Where the parser of message definitions was: it is :mod:`mic_controller.wire.msgdef` now.

Kept for the importers of ``mic_controller.analysis.msgdef`` that have not moved yet.
"""

from mic_controller.wire.msgdef import Field, MsgSpec, SchemaError, normalize, parse_schema

__all__ = ["Field", "MsgSpec", "SchemaError", "normalize", "parse_schema"]
