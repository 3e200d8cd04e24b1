"""Shared pytest set-up: the hypothesis profiles of the property (fuzz) tests.

  * `ci` (default): derandomized, so every run of the suite tries the same examples; the fuzz tests choose a
    few hundred examples per reader (`tests/fuzzing.py: fuzz_settings`), within the suite's time aim;
  * `long`: random, `T2LM_FUZZ_EXAMPLES` (default 10,000) examples per fuzz test
    (`python3 experiments/fuzz.py` selects it and records the counts in experiments/results/fuzz.md).

Select one with `HYPOTHESIS_PROFILE=long`.
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

_SUPPRESSED = [HealthCheck.function_scoped_fixture, HealthCheck.too_slow, HealthCheck.data_too_large,
               HealthCheck.filter_too_much]

settings.register_profile("ci", derandomize=True, deadline=None, suppress_health_check=_SUPPRESSED,
                          print_blob=True)
settings.register_profile("long", derandomize=False, deadline=None, suppress_health_check=_SUPPRESSED,
                          print_blob=True, database=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

