"""Identification: excitation (:mod:`.excitation`), base parameters (:mod:`.base`), data and the
zero-phase filter (:mod:`.data`), estimators (:mod:`.estimate`), the pipeline and payload identification
(:mod:`.pipeline`), the identified model's files (:mod:`.output`) and the `soarobot identify` run (:mod:`.run`)."""

from .base import BaseMap, base_parameters
from .data import Record, filtfilt, prepare, read_csv
from .estimate import consistent, ols, wls
from .excitation import FourierExcitation, optimise_excitation
from .pipeline import identify, identify_payload, record_on_plant

__all__ = [
    "BaseMap",
    "base_parameters",
    "Record",
    "filtfilt",
    "prepare",
    "read_csv",
    "consistent",
    "ols",
    "wls",
    "FourierExcitation",
    "optimise_excitation",
    "identify",
    "identify_payload",
    "record_on_plant",
]
