"""The tables of the headroom section of active_touch.md, from the JSON files beside this
script: python summarise.py

* candidate_gains_*.json, hypotheses_*.json: per view, the within-view Spearman correlation
  of each thing the robot can compute with a candidate's true 40^3 Jaccard gain, and the
  mean gain of the candidate that thing ranks first against a random candidate (Wilcoxon);
  also every feature together (a ridge fit on within-view z-scores and their squares,
  leaving each mesh out in turn);
* retest_*.json: how much of a move's gain the contact-localisation error decides;
* honest_oracle_*.json (3 views an object), honest_oracle10_*.json (10): J80 and J40
  against moves per policy, paired with `random`.
"""
import glob
import os
from collections import defaultdict

import numpy as np
from scipy.stats import spearmanr, wilcoxon

from visuotactile.io import read_json

HERE = os.path.dirname(os.path.abspath(__file__))


def load(prefix):
    # plain or gzip-compressed (tools/compress_results.py)
    return [r for f in sorted(glob.glob(os.path.join(HERE, prefix + "_*.json*")))
            for r in read_json(f)]


def by_view(rows):
    views = defaultdict(list)
    for r in rows:
        views[(r["mesh"], r["view"])].append(r)
    return list(views.values())


def zscore(a):
    s = a.std()
    return (a - a.mean()) / s if s > 0 else a * 0.0


def ranking_table(views, features, gain="gain"):
    """Rows: feature, mean within-view Spearman, gain of its pick, minus random, p."""
    rand = np.array([np.mean([r[gain] for r in v]) for v in views])
    out = []
    for name, f in features.items():
        rhos, picks = [], []
        for v in views:
            x, y = np.array([f(r) for r in v]), np.array([r[gain] for r in v])
            if np.ptp(x) > 0 and np.ptp(y) > 0:
                rhos.append(spearmanr(x, y)[0])
            picks.append(y[np.argmax(x)])
        d = np.array(picks) - rand
        out.append((name, np.nanmean(rhos), np.mean(picks), d.mean(), wilcoxon(d)[1] if np.any(d) else 1.0))
    return rand.mean(), np.mean([max(r[gain] for r in v) for v in views]), out


def combined(views, names):
    """Every feature together, fitted on the other meshes' views (ridge, within-view z)."""
    X, Y, G, M = [], [], [], []
    for v in views:
        F = np.array([[r[n] for n in names] for r in v], float)
        F = np.column_stack([zscore(F[:, i]) for i in range(F.shape[1])])
        X.append(np.column_stack([F, F ** 2]))
        g = np.array([r["gain"] for r in v])
        Y.append(zscore(g)); G.append(g); M.append(v[0]["mesh"])
    rhos, d = [], []
    for hold in sorted(set(M)):
        tr = [i for i, m in enumerate(M) if m != hold]
        A, b = np.vstack([X[i] for i in tr]), np.concatenate([Y[i] for i in tr])
        w = np.linalg.solve(A.T @ A + 10.0 * np.eye(A.shape[1]), A.T @ b)
        for i in (i for i, m in enumerate(M) if m == hold):
            s = X[i] @ w
            if np.ptp(G[i]) > 0:
                rhos.append(spearmanr(s, G[i])[0])
            d.append(G[i][np.argmax(s)] - G[i].mean())
    d = np.array(d)
    return np.nanmean(rhos), d.mean(), wilcoxon(d)[1]


def print_ranking(title, table):
    rand, best, rows = table
    print(f"\n{title}: random candidate {rand:+.4f}, best of the view's candidates {best:+.4f}")
    print("| ranked by | within-view Spearman | gain of its pick | minus random (p) |\n|---|---|---|---|")
    for name, rho, pick, d, p in rows:
        print(f"| {name} | {rho:+.3f} | {pick:+.4f} | {d:+.4f} ({p:.3f}) |")


def policy_tables(prefix):
    """J80 and J40 against moves per policy, paired with `random` (honest_oracle.py's files)."""
    rows = load(prefix)
    if not rows:
        return
    T = defaultdict(dict)
    for r in rows:
        T[(r["mesh"], r["view"], r["moves"])][r["policy"]] = r
    keys = sorted({(m, v) for m, v, _ in T})
    pols = ("random", "uncertainty", "honest", "oracle")
    for metric in ("j80", "j40"):
        print(f"\n{prefix} {metric}, {len(keys)} views")
        print("| moves | " + " | ".join(pols) + " | honest - random (p) | uncertainty - random (p) |")
        print("|---" * (len(pols) + 3) + "|")
        means = defaultdict(list)
        for k in sorted({k for _, _, k in T}):
            x = {p: np.array([T[(m, v, k)][p][metric] for m, v in keys]) for p in pols}
            cells = []
            for q in ("honest", "uncertainty"):
                d = x[q] - x["random"]
                cells.append(f"{d.mean():+.4f} ({wilcoxon(d)[1]:.4f})" if np.any(d) else "-")
                if k:
                    means[q].append(d)
            print(f"| {k} | " + " | ".join(f"{x[p].mean():.3f}" for p in pols) + " | " + " | ".join(cells) + " |")
        print("mean over K = 1..6 (per view): " + ", ".join(
            f"{q} {np.mean(means[q]):+.4f} (p {wilcoxon(np.mean(means[q], axis=0))[1]:.4f})" for q in means))


def main():
    views = by_view(load("candidate_gains"))
    feats = {n: (lambda r, n=n: r[n]) for n in
             ("swept", "nofinger", "contact", "p_contact", "n_self", "dh", "dp", "flips", "tilt", "n_true")}
    print(f"{len(views)} views of training meshes, {sum(map(len, views))} candidates")
    print_ranking("candidate_gains", ranking_table(views, feats))
    rho, d, p = combined(views, ["swept", "contact", "nofinger", "p_contact", "dh", "dp", "flips",
                                 "n_self", "tilt", "spread"])
    print(f"all features, ridge, leave one mesh out: Spearman {rho:+.3f}, pick minus random {d:+.4f} (p {p:.3f})")

    hv = by_view(load("hypotheses"))
    print_ranking("hypotheses", ranking_table(hv, {
        "swept": lambda r: r["swept"],
        **{f"gain on the completion at {lv}": (lambda r, lv=lv: r.get(f"h{lv}", 0.0)) for lv in (0.3, 0.5, 0.7)},
        "the three summed": lambda r: sum(r.get(f"h{lv}", 0.0) for lv in (0.3, 0.5, 0.7))}))

    rv = by_view(load("retest"))
    arr = lambda v, k: np.array([r[k] for r in v])
    rho_ab = np.nanmean([spearmanr(arr(v, "gain"), arr(v, "gain_b"))[0] for v in rv
                         if np.ptp(arr(v, "gain")) > 0 and np.ptp(arr(v, "gain_b")) > 0])
    within = np.mean([np.var(arr(v, "gain")) for v in rv])
    noise = np.mean([np.mean((arr(v, "gain") - arr(v, "gain_b")) ** 2) / 2 for v in rv])
    picks = {"a random candidate": [arr(v, "gain_b").mean() for v in rv],
             "the best on another error draw": [arr(v, "gain_b")[np.argmax(arr(v, "gain"))] for v in rv],
             "the best on exact contacts": [arr(v, "gain_b")[np.argmax(arr(v, "gain_0"))] for v in rv],
             "the best on its own draw": [arr(v, "gain_b").max() for v in rv],
             "swept": [arr(v, "gain_b")[np.argmax(arr(v, "swept"))] for v in rv]}
    print(f"\nretest: {len(rv)} views; within-view Spearman of two error draws {rho_ab:+.3f}; "
          f"share of the within-view variance that is the error draw {noise / within:.0%}")
    for k, x in picks.items():
        print(f"| {k} | {np.mean(x):+.4f} |")

    policy_tables("honest_oracle")     # 3 views an object
    policy_tables("honest_oracle10")   # 10 views an object


if __name__ == "__main__":
    main()
