"""Shared pytest settings. Under CI (CI=true) hypothesis runs derandomized, so that a property test explores the
same examples on every CI run and a landing is never decided by a new random draw; locally it keeps exploring."""

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")
