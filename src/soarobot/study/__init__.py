"""The thesis's chapter 6 reproduced: scenarios (TOML), parallel runs, figures and a comparison table."""

from .runner import run_study
from .scenarios import DEFAULT_CONFIG, Scenario, StudyConfig, load_config

__all__ = ["DEFAULT_CONFIG", "Scenario", "StudyConfig", "load_config", "run_study"]
