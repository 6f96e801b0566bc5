"""The tolerances of the claim tests (sections 3.2-3.4), each with its reason.

A claim of the paper is stated in words ("as many worlds", "comparable steps", "far
better", "within about 40 worlds"); each word becomes one margin here, chosen from the
paper's own tables and printed, with its reason, in the report's method section.
"""

from __future__ import annotations

# the bootstrap's constants are listed with the tolerances (REASONS), defined once in bootstrap.py
from sins_cli.analysis.bootstrap import BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, CONFIDENCE, FEW_REPLICATIONS  # noqa: F401

SOLVED_MARGIN_PP = 2.0
STEPS_COMPARABLE = 0.10
FAR_BETTER_SOLVED_PP = 5.0
FAR_BETTER_STEPS_RATIO = 0.80
LEARN_FIRST = 5
LEARN_EARLY = 20
LEARN_ABOUT_WORLDS = 40
LEARN_GAIN = 0.10
LEARN_TOLERANCE = 0.10
NO_LATER_GAIN = 0.10
COLLISION_SLACK = 0.1
SWITCH_SOLVED_PCT = 97.0

# one line of reason per constant (printed in the report's method section)
REASONS = {
    "BOOTSTRAP_RESAMPLES": "2000 resamples keep the Monte Carlo error of a 2.5% quantile well below the CI width",
    "BOOTSTRAP_SEED": "a fixed root seed (each comparison adds its label): two reports of the same results agree",
    "CONFIDENCE": "the level of the estimators' confidence intervals",
    "FEW_REPLICATIONS": "below this the bootstrap over replications is coarse (2 replications: 3 distinct resamples)",
    "SOLVED_MARGIN_PP": "'solves as many worlds' = at most 2 points fewer (1 world in 50; Table 2 spans 1.5 points)",
    "STEPS_COMPARABLE": "'comparable steps' = at most 10% more steps (Table 2: sins 68.9 vs static15 69.1)",
    "FAR_BETTER_SOLVED_PP": "'far better' in solved worlds = more than 5 points (Table 3: sins 100 vs staticH 82)",
    "FAR_BETTER_STEPS_RATIO": "'far better' in steps = at least 20% fewer (Table 2: 68.9 vs 108.5 steps, 36% fewer)",
    "LEARN_FIRST": "C6: the first window of a learning curve, worlds 0-4 (a learner settling in 2-4 worlds shows here)",
    "LEARN_EARLY": "C6: the second window, worlds 5-19, and the third, 20-39 (D62)",
    "LEARN_ABOUT_WORLDS": "C6: the paper's 'about 40 worlds' (section 3.4): the settled gain is worlds 40 to the end",
    "LEARN_GAIN": "C6 'learns' = the settled worlds take at least 10% fewer steps than the frozen learner "
                  "(C1's 'comparable' is 10%: the gain is more than comparable)",
    "LEARN_TOLERANCE": "C6 'within about 40 worlds' = the gain of worlds 120-199 at most 10% above 40-119's "
                       "(no later window improves on world 40's)",
    "NO_LATER_GAIN": "C6 'no later gain' = 30-40 cases end (worlds 120-199) with a gain at most 10% above 10-20's",
    "COLLISION_SLACK": "C12 'as good' in collisions = at most 10% more plus 0.1 per world (1 in 10 worlds): "
                       "a system with almost none is as good as one with none",
    "SWITCH_SOLVED_PCT": "'continued to solve 100%' = at least 97% (6 failures in 200 worlds)",
}


def value(name: str) -> float:
    """The value of a constant named in REASONS."""
    return float(globals()[name])

