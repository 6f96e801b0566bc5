"""The robustness grid's verdicts: claims x conditions, and what each claim's verdict depends on.

Input: one row per (condition, claim) with the verdict (``verdict_rows``) and one per comparison
(``comparison_rows``, with the estimate and standard error over that condition's replications that
``sins_cli.analysis.pooling`` pools over the root seeds, D117), from the claims tested under every condition.
``summary`` gives per claim the baseline's verdict, how many seeds and readings it holds on, the pooled
verdict (when given the pooled rows) and a label with a direction (``label``):

- "holds on every seed and reading", "fails on every seed and reading", "inconclusive on every seed and
  reading" when every condition agrees;
- otherwise "holds on k of n seeds, j of m readings", the readings whose verdict differs from the
  baseline's in ``readings_changing``.

``flips`` lists, for every condition whose verdict of a claim differs from the baseline's, the
comparisons whose verdict moved, with both estimates and intervals.
"""

from __future__ import annotations

import pandas as pd

from sins_cli.analysis.familywise import t_statistic
from sins_cli.analysis.verdicts import FAILS, HOLDS, INCONCLUSIVE, NOT_RUN

ROBUST, SEED, READING, NO_GRID = "robust", "seed-sensitive", "reading-sensitive", "no robustness results"
VERDICT_COLUMNS = ["condition", "kind", "claim", "verdict"]
COMPARISON_COLUMNS = ["condition", "kind", "claim", "comparison", "estimate", "lo", "hi", "verdict", "statistic",
                      "criterion", "n", "estimate_t", "se", "familywise"]
EVERY = {HOLDS: "holds on every seed and reading", FAILS: "fails on every seed and reading",
         INCONCLUSIVE: "inconclusive on every seed and reading"}


def verdict_rows(condition: str, kind: str, claims: list) -> list[dict]:
    return [{"condition": condition, "kind": kind, "claim": c.id, "verdict": c.verdict} for c in claims]


def _spread(comp) -> tuple:
    """(statistic, n, estimate, SE) over replications of a comparison (D117: a one-system value is a mean);
    NaN over one replication's worlds."""
    vals = getattr(comp, "values", ())
    if not vals or len(vals[0]) < 2:
        return comp.statistic, 1, float("nan"), float("nan")
    name = "mean" if vals[1] is None else comp.statistic
    est, se, _ = t_statistic(vals[0], vals[1], name)
    return name, len(vals[0]), est, se


def comparison_rows(condition: str, kind: str, claims: list) -> list[dict]:
    rows = []
    for c in claims:
        for comp in c.comparisons:
            name, n, est, se = _spread(comp)
            rows.append({"condition": condition, "kind": kind, "claim": c.id, "comparison": comp.label,
                         "estimate": float(comp.estimate), "lo": float(comp.lo), "hi": float(comp.hi),
                         "verdict": comp.verdict, "statistic": name, "criterion": comp.criterion, "n": int(n),
                         "estimate_t": est, "se": se, "familywise": getattr(comp, "familywise", "")})
    return rows


def label_of(seeds: pd.Series, readings: pd.Series) -> str:
    """The directional label of a claim from its verdicts on the seeds and the readings (not run left out)."""
    s = [v for v in seeds if v != NOT_RUN]
    r = [v for v in readings if v != NOT_RUN]
    every = s + r
    if every and len(set(every)) == 1 and every[0] in EVERY:
        return EVERY[every[0]]
    text = f"holds on {sum(v == HOLDS for v in s)} of {len(s)} seeds"
    return text + (f", {sum(v == HOLDS for v in r)} of {len(r)} readings" if r else "")


def summary(verdicts: pd.DataFrame, pooled: pd.DataFrame | None = None) -> pd.DataFrame:
    """One row per claim: baseline verdict, holds on k of n seeds (baseline included), in j of m readings,
    how many conditions give another verdict, the directional label, the readings that change it, and with
    ``pooled`` (``pooling.pooled``'s rows) the pooled verdict, its models and its heterogeneous comparisons."""
    from sins_cli.analysis.pooling import pooled_claims

    pc = None if pooled is None else pooled_claims(pooled, verdicts).set_index("claim")
    rows = []
    claims = list(dict.fromkeys(verdicts["claim"]))
    for cid in claims:
        v = verdicts[verdicts["claim"] == cid]
        base = v[v["kind"] == "baseline"]["verdict"]
        base = str(base.iloc[0]) if len(base) else NOT_RUN
        seeds = v[v["kind"].isin(["baseline", "seed"])]
        readings = v[v["kind"] == "reading"]
        seed_flips = seeds[seeds["verdict"] != base]["condition"].tolist()
        reading_flips = readings[readings["verdict"] != base]["condition"].tolist()
        if seed_flips:
            label = SEED
        elif reading_flips:
            label = READING
        else:
            label = ROBUST
        direction = label_of(seeds["verdict"], readings["verdict"])
        changing = ", ".join(reading_flips)
        row = {"claim": cid, "baseline": base,
               "seeds_holds": int((seeds["verdict"] == HOLDS).sum()), "seeds": len(seeds),
               "readings_holds": int((readings["verdict"] == HOLDS).sum()), "readings": len(readings),
               "seed_flips": ", ".join(seed_flips), "reading_flips": changing,
               "robustness": label, "label": direction, "readings_changing": changing,
               "seeds_holding": f"{int((seeds['verdict'] == HOLDS).sum())} of {len(seeds)}",
               "readings_holding": f"{int((readings['verdict'] == HOLDS).sum())} of {len(readings)}",
               "column": direction + (f" (readings that change it: {changing})" if changing else "")}
        if pc is not None:
            got = pc.loc[cid] if cid in pc.index else None
            row.update(pooled_verdict=NOT_RUN if got is None else got["pooled_verdict"],
                       pooled_models="" if got is None else got["pooled_models"],
                       heterogeneous=0 if got is None else int(got["heterogeneous"]))
        rows.append(row)
    return pd.DataFrame(rows)


def column_text(label: str, seed_flips: list, reading_flips: list) -> str:
    """The paper report's robustness column for one claim."""
    if label == ROBUST:
        return ROBUST
    if label == SEED:
        extra = f"; readings too: {', '.join(reading_flips)}" if reading_flips else ""
        return f"{SEED} ({', '.join(seed_flips)}){extra}"
    return f"{READING} ({', '.join(reading_flips)})"


def flips(verdicts: pd.DataFrame, comparisons: pd.DataFrame) -> pd.DataFrame:
    """Per (claim, condition) whose verdict differs from the baseline's: the comparisons whose verdict
    moved, the baseline's and the condition's estimate and interval."""
    base_v = verdicts[verdicts["kind"] == "baseline"].set_index("claim")["verdict"]
    base_c = comparisons[comparisons["kind"] == "baseline"].set_index(["claim", "comparison"])
    rows = []
    for r in verdicts[verdicts["kind"] != "baseline"].itertuples():
        if r.claim not in base_v or r.verdict == base_v[r.claim]:
            continue
        mine = comparisons[(comparisons["condition"] == r.condition) & (comparisons["claim"] == r.claim)]
        moved = 0
        for c in mine.itertuples():
            key = (r.claim, c.comparison)
            if key not in base_c.index:
                continue
            b = base_c.loc[key]
            if b["verdict"] == c.verdict:
                continue
            moved += 1
            rows.append({"claim": r.claim, "condition": r.condition, "kind": r.kind, "baseline_verdict": base_v[r.claim],
                         "verdict": r.verdict, "comparison": c.comparison, "baseline_estimate": float(b["estimate"]),
                         "baseline_lo": float(b["lo"]), "baseline_hi": float(b["hi"]), "estimate": c.estimate,
                         "lo": c.lo, "hi": c.hi, "comparison_verdict": c.verdict,
                         "baseline_comparison_verdict": b["verdict"]})
        if not moved:
            rows.append({"claim": r.claim, "condition": r.condition, "kind": r.kind, "baseline_verdict": base_v[r.claim],
                         "verdict": r.verdict, "comparison": "(not run under one of the two)"})
    return pd.DataFrame(rows, columns=["claim", "condition", "kind", "baseline_verdict", "verdict", "comparison",
                                       "baseline_estimate", "baseline_lo", "baseline_hi", "estimate", "lo", "hi",
                                       "comparison_verdict", "baseline_comparison_verdict"])


# SINS and SINS+ against the peers under every root seed (docs/robustness.md, D93)
PEER_COLUMNS = ["condition", "seed_condition", "base", "peer", "world_set", "estimator", "estimate", "lo", "hi",
                "method", "verdict"]


def peer_rows(condition: str, seed_condition: str, base: str, comp: pd.DataFrame) -> list[dict]:
    """One row per comparison of ``base`` with a peer (``sins_cli.analysis.peers.comparisons``), with the interval
    that decided it."""
    from sins_cli.analysis.peers import interval_of

    rows = []
    for r in comp.itertuples():
        lo, hi = interval_of(r, r.method)
        rows.append({"condition": condition, "seed_condition": seed_condition, "base": base, "peer": r.peer,
                     "world_set": r.world_set, "estimator": r.estimator, "estimate": float(r.estimate),
                     "lo": float(lo), "hi": float(hi), "method": r.method, "verdict": r.verdict})
    return rows


def peer_summary(rows: pd.DataFrame) -> pd.DataFrame:
    """Per comparison (base, peer, world set, estimator): the baseline's verdict, on how many root seeds (the
    baseline's included) the verdict is the same, and the label: robust when it is the same on every seed."""
    key = ["base", "peer", "world_set", "estimator"]
    base = rows[rows["seed_condition"] == "baseline"].set_index(key)["verdict"]
    out = []
    for k, g in rows.groupby(key, sort=False):
        b = base.get(k)
        if b is None:
            continue
        same = int((g["verdict"] == b).sum())
        out.append({**dict(zip(key, k)), "baseline": b, "same": same, "seeds": len(g),
                    "robustness": ROBUST if same == len(g) else SEED,
                    "other_verdicts": ", ".join(f"{c}: {v}" for c, v in zip(g["seed_condition"], g["verdict"])
                                                if v != b)})
    return pd.DataFrame(out, columns=key + ["baseline", "same", "seeds", "robustness", "other_verdicts"])


def peer_counts(rows: pd.DataFrame, summary: pd.DataFrame, better: str, worse: str) -> pd.DataFrame:
    """Per (base, peer): for every condition, the comparisons where the base is better / worse; and how many of
    the baseline's better and worse verdicts are robust."""
    out = []
    for (b, p), g in rows.groupby(["base", "peer"], sort=False):
        s = summary[(summary["base"] == b) & (summary["peer"] == p)]
        row = {"base": b, "peer": p, "comparisons": int(len(s))}
        for cond, c in g.groupby("seed_condition", sort=False):
            row[f"{cond}_better"] = int((c["verdict"] == better).sum())
            row[f"{cond}_worse"] = int((c["verdict"] == worse).sum())
        for v, name in ((better, "better"), (worse, "worse")):
            mine = s[s["baseline"] == v]
            row[f"baseline_{name}"] = int(len(mine))
            row[f"robust_{name}"] = int((mine["robustness"] == ROBUST).sum())
        out.append(row)
    return pd.DataFrame(out)
