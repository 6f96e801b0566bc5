"""The claims pooled over the root seeds of the robustness grid (D117).

Every claim comparison of the grid's root-seed conditions (``baseline`` and ``seed-*``) carries its
estimate and standard error over that seed's own replications (``robustness.comparison_rows``). Per
comparison, ``pool`` combines the seeds by inverse variance (fixed effect,
``statsmodels.stats.meta_analysis.combine_effects``) with Cochran's Q; when Q's p-value is below
``ALPHA_HET`` the DerSimonian-Laird random-effects pool is used instead. Ratios are pooled on the log scale.
The pooled 95% interval is tested against the comparison's criterion, and ``pooled_claims`` decides each
claim from its pooled comparisons by the family-wise rule of D118 (normal p-values).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from sins_cli.analysis.bootstrap import CONFIDENCE
from sins_cli.analysis.familywise import p_values, verdicts as familywise_verdicts
from sins_cli.analysis.verdicts import INCONCLUSIVE, NOT_RUN, margin_of, verdict

ALPHA_HET = 0.10  # D117: Cochran's Q p-value below which the seeds are pooled with random effects
SEED_KINDS = ("baseline", "seed")
COLUMNS = ["claim", "comparison", "statistic", "k", "n_per_seed", "estimate_fixed", "lo_fixed", "hi_fixed", "q",
           "q_p", "i2", "tau2", "model", "estimate", "lo", "hi", "criterion", "verdict", "p_hold", "p_fail"]


def _z() -> float:
    from scipy.special import ndtri

    return float(ndtri(0.5 + CONFIDENCE / 2.0))


def pool(estimates, ses, statistic: str, criterion: str, alpha_het: float = ALPHA_HET) -> dict:
    """One comparison pooled over seeds: estimates and their standard errors (a ratio's on its own scale;
    pooled as log R with SE / R). Seeds with a NaN or a zero SE are left out; fewer than 2 left: no pool."""
    est, se = np.asarray(estimates, float), np.asarray(ses, float)
    ok = np.isfinite(est) & np.isfinite(se) & (se > 0)
    if statistic == "ratio":
        ok &= est > 0
    est, se = est[ok], se[ok]
    margin, side = margin_of(criterion)
    nan = float("nan")
    row = {"statistic": statistic, "k": int(len(est)), "estimate_fixed": nan, "lo_fixed": nan, "hi_fixed": nan,
           "q": nan, "q_p": nan, "i2": nan, "tau2": nan, "model": "", "estimate": nan, "lo": nan, "hi": nan,
           "criterion": criterion, "verdict": INCONCLUSIVE, "p_hold": nan, "p_fail": nan}
    if len(est) < 2:
        row["model"] = "fewer than 2 seeds"
        return row
    log = statistic == "ratio"
    y, s = (np.log(est), se / est) if log else (est, se)
    from scipy.special import chdtrc
    from statsmodels.stats.meta_analysis import combine_effects

    with np.errstate(divide="ignore", invalid="ignore"):  # seeds that agree exactly: Q = 0, I^2 0 / 0
        r = combine_effects(y, s ** 2, method_re="chi2")  # "chi2": the DerSimonian-Laird moment estimate of tau^2
    q = float(r.q)
    q_p = float(chdtrc(len(y) - 1, q))
    z = _z()
    back = np.exp if log else (lambda x: x)
    fe, fe_sd = float(r.mean_effect_fe), float(r.sd_eff_w_fe)
    row.update(estimate_fixed=float(back(fe)), lo_fixed=float(back(fe - z * fe_sd)), hi_fixed=float(back(fe + z * fe_sd)),
               q=q, q_p=q_p, i2=max(0.0, float(np.nan_to_num(r.i2))), tau2=float(r.tau2))
    random = q_p < alpha_het
    m, sd = (float(r.mean_effect_re), float(r.sd_eff_w_re)) if random else (fe, fe_sd)
    row.update(model="random" if random else "fixed", estimate=float(back(m)), lo=float(back(m - z * sd)),
               hi=float(back(m + z * sd)))
    row["verdict"] = verdict(row["lo"], row["hi"], margin, side)
    m_margin = math.log(margin) if log and margin > 0 else margin
    row["p_hold"], row["p_fail"] = p_values(m, sd, math.inf, m_margin, side)
    return row


def pooled(comparisons: pd.DataFrame, alpha_het: float = ALPHA_HET) -> pd.DataFrame:
    """pooled.parquet: one row per claim comparison of the root-seed conditions (``COLUMNS``)."""
    need = {"statistic", "se", "n", "criterion", "estimate_t"}
    if comparisons is None or not len(comparisons) or not need <= set(comparisons.columns):
        return pd.DataFrame(columns=COLUMNS)
    seeds = comparisons[comparisons["kind"].isin(SEED_KINDS)]
    rows = []
    for (cid, label), g in seeds.groupby(["claim", "comparison"], sort=False):
        g = g[g["n"] >= 2]
        stat = str(seeds.loc[(seeds["claim"] == cid) & (seeds["comparison"] == label), "statistic"].iloc[0])
        crit = str(seeds.loc[(seeds["claim"] == cid) & (seeds["comparison"] == label), "criterion"].iloc[0])
        row = pool(g["estimate_t"], g["se"], stat, crit, alpha_het)
        ns = sorted({int(x) for x in g["n"]})
        rows.append({"claim": cid, "comparison": label, "n_per_seed": ", ".join(map(str, ns)), **row})
    return pd.DataFrame(rows, columns=COLUMNS)


def pooled_claims(pooled_rows: pd.DataFrame, verdicts: pd.DataFrame | None = None) -> pd.DataFrame:
    """Per claim: the pooled verdict (D118's rule on the pooled comparisons, the claim's combining rule),
    the models used ("fixed 5, random 1") and how many comparisons are heterogeneous (Q p < ALPHA_HET).
    A claim the grid did not run on every seed, or with no comparison, is ``not run``."""
    from sins_cli.analysis.claims import CLAIMS

    combine = {e[0]: e[6] for e in CLAIMS}
    out = []
    ids = list(dict.fromkeys(pooled_rows["claim"])) if len(pooled_rows) else []
    if verdicts is not None and len(verdicts):
        ids = list(dict.fromkeys(list(verdicts["claim"]) + ids))
    for cid in ids:
        g = pooled_rows[pooled_rows["claim"] == cid] if len(pooled_rows) else pooled_rows
        if not len(g):
            out.append({"claim": cid, "pooled_verdict": NOT_RUN, "pooled_models": "", "heterogeneous": 0})
            continue
        fw = familywise_verdicts(cid, list(g["verdict"]), g["p_hold"].to_numpy(float), g["p_fail"].to_numpy(float))
        models = g["model"].value_counts()
        text = ", ".join(f"{m} {int(models[m])}" for m in ("fixed", "random") if m in models)
        other = int(len(g) - models.get("fixed", 0) - models.get("random", 0))
        if other:
            text += (", " if text else "") + f"not pooled {other}"
        out.append({"claim": cid, "pooled_verdict": combine[cid](fw) if cid in combine else INCONCLUSIVE,
                    "pooled_models": text, "heterogeneous": int((g["q_p"] < ALPHA_HET).sum())})
    return pd.DataFrame(out, columns=["claim", "pooled_verdict", "pooled_models", "heterogeneous"])
