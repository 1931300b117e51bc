"""A run parameter's declaration, and the error a bad one raises.

Every parameter is declared once, where it belongs: the common ones in rollpack.params, those only
a scenario reads in its module (rollpack.scenarios), each with its default, SI unit, rule and one
line of doc. rollpack.params merges them into the run's parameters, and the manual's parameter
reference is generated from the same declarations.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable


class ParameterError(ValueError):
    """A parameter is unknown or has an invalid value; the message names it."""


@dataclass(frozen=True)
class Param:
    name: str
    default: object
    unit: str             # SI unit of the value ("-" for a pure number, "" for a word)
    doc: str              # one line: what it is
    rule: str = ""        # what a valid value is, as the refusal says it ("must be > 0"); "" for none
    check: Callable | None = None  # merged params -> bool: the rule, on the whole parameter set
    scope: str = "common"  # who reads it: common, engine=native, operational, or (merged) the scenarios
