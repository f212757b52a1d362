"""The oracle stage's ``--params``: the config's oracle block plus levels, power and seed.

One parser for every oracle command, so that a key means the same thing to the oracle and
to its baselines; each command reads only the keys it needs.
"""

from __future__ import annotations

from lightning_pipe.params import Params, parse_json_object

ORACLE_KEYS = frozenset({"levels", "weights", "power", "feedback", "figure", "seed",
                         "calibration"})
PARAMS_HELP = ("the oracle block as JSON: levels, weights {lambda_D, lambda_P, lambda_M, "
               "lambda_S}, power {slope, intercept}, feedback {...}, figure {insets}, "
               "calibration {...}, seed (missing keys take the schema's defaults)")


def parse_params(text: str) -> Params:
    """``--params`` text -> Params with the schema's defaults filled in.

    ``weights`` stays absent unless given: absent means "--weights FILE" (the tuned weights).
    """
    return Params.from_schema("oracle", parse_json_object(text), known=ORACLE_KEYS,
                              skip=("weights",),
                              extra={"levels": "levels", "power": "power", "seed": "seed"})
